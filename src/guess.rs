//! Default initial guesses, computed from the request alone (no per-example tuning).
//!
//! A cubic Hermite curve joins the start and goal positions with tangents along the start and goal
//! headings, driven either forwards or in reverse; the heading follows the curve's tangent and is
//! corrected linearly along the path so that it ends at φ_F literally (no wrapping). Of the two
//! directions the one needing the least extra rotation wins (shorter path on ties). The robot
//! follows the curve with a smooth rest-to-rest profile σ(τ) = τ − sin(2πτ)/(2π), timed so that the
//! peak accelerations use half the torque limit, and the periods are uniform. States, wheel speeds
//! and accelerations are sampled from that motion, so the guess nearly satisfies the dynamics.
use crate::problem::Problem;
use crate::solver::Guess;
use crate::solver::ocp::{Ocp, VecU, VecX};
use std::f64::consts::PI;

/// Samples of a path: positions and headings at equally spaced curve parameters, and arc length.
struct Path {
    pts: Vec<[f64; 3]>,
    arc: Vec<f64>,
}

impl Path {
    fn length(&self) -> f64 {
        *self.arc.last().unwrap_or(&0.0)
    }

    /// Position and heading at arc fraction σ ∈ [0, 1].
    fn at(&self, sigma: f64) -> [f64; 3] {
        let total = self.length();
        if total <= 0.0 || self.pts.len() < 2 {
            let n = self.pts.len() - 1;
            let i = ((sigma * n as f64).floor() as usize).min(n.saturating_sub(1));
            let f = sigma * n as f64 - i as f64;
            let (a, b) = (self.pts[i], self.pts[(i + 1).min(n)]);
            return [
                a[0] + f * (b[0] - a[0]),
                a[1] + f * (b[1] - a[1]),
                a[2] + f * (b[2] - a[2]),
            ];
        }
        let target = sigma.clamp(0.0, 1.0) * total;
        let i = match self
            .arc
            .binary_search_by(|a| a.partial_cmp(&target).unwrap())
        {
            Ok(i) => i.min(self.pts.len() - 2),
            Err(i) => i.saturating_sub(1).min(self.pts.len() - 2),
        };
        let span = self.arc[i + 1] - self.arc[i];
        let f = if span > 0.0 {
            (target - self.arc[i]) / span
        } else {
            0.0
        };
        let (a, b) = (self.pts[i], self.pts[i + 1]);
        [
            a[0] + f * (b[0] - a[0]),
            a[1] + f * (b[1] - a[1]),
            a[2] + f * (b[2] - a[2]),
        ]
    }
}

const SAMPLES: usize = 400;

/// The Hermite path driven forwards (`reverse` false) or backwards, heading corrected to end at φ_F.
fn hermite(problem: &Problem, reverse: bool, tangent: f64) -> (Path, f64) {
    let s = problem.spec();
    spline(
        problem,
        &[[s.start.x, s.start.y], [s.goal.x, s.goal.y]],
        reverse,
        tangent,
    )
}

/// A piecewise cubic Hermite path through `points` (start first, goal last), driven forwards
/// (`reverse` false) or backwards: tangents along the start and goal headings at the ends
/// (`tangent` times the adjacent segment's length), Catmull-Rom tangents between. The heading
/// follows the curve and is corrected linearly along it so that it ends at φ_F; the correction's
/// size is returned with the path.
fn spline(problem: &Problem, points: &[[f64; 2]], reverse: bool, tangent: f64) -> (Path, f64) {
    let s = problem.spec();
    let segments = points.len().saturating_sub(1).max(1);
    let seg_len = |i: usize| {
        let (a, b) = (points[i], points[(i + 1).min(points.len() - 1)]);
        (b[0] - a[0]).hypot(b[1] - a[1])
    };
    let sign = if reverse { -1.0 } else { 1.0 };
    let last = points.len() - 1;
    let tangents: Vec<[f64; 2]> = (0..points.len())
        .map(|i| {
            if i == 0 || i == last {
                let (h, len) = if i == 0 {
                    (s.start.heading, seg_len(0))
                } else {
                    (s.goal.heading, seg_len(last.saturating_sub(1)))
                };
                [
                    sign * tangent * len * h.cos(),
                    sign * tangent * len * h.sin(),
                ]
            } else {
                [
                    (points[i + 1][0] - points[i - 1][0]) / 2.0,
                    (points[i + 1][1] - points[i - 1][1]) / 2.0,
                ]
            }
        })
        .collect();
    let per = (SAMPLES / segments).max(1);
    let mut pts = Vec::with_capacity(per * segments + 1);
    let mut arc = Vec::with_capacity(per * segments + 1);
    let mut heading = s.start.heading;
    let mut prev: Option<[f64; 2]> = None;
    let mut length = 0.0;
    for seg in 0..segments {
        let (p0, p1) = (points[seg], points[(seg + 1).min(last)]);
        let (m0, m1) = (tangents[seg], tangents[(seg + 1).min(last)]);
        let scale = seg_len(seg).max(1e-300);
        for i in usize::from(seg > 0)..=per {
            let t = i as f64 / per as f64;
            let (t2, t3) = (t * t, t * t * t);
            let (h00, h10, h01, h11) = (
                2.0 * t3 - 3.0 * t2 + 1.0,
                t3 - 2.0 * t2 + t,
                -2.0 * t3 + 3.0 * t2,
                t3 - t2,
            );
            let (d00, d10, d01, d11) = (
                6.0 * t2 - 6.0 * t,
                3.0 * t2 - 4.0 * t + 1.0,
                -6.0 * t2 + 6.0 * t,
                3.0 * t2 - 2.0 * t,
            );
            let p = [
                h00 * p0[0] + h10 * m0[0] + h01 * p1[0] + h11 * m1[0],
                h00 * p0[1] + h10 * m0[1] + h01 * p1[1] + h11 * m1[1],
            ];
            let dp = [
                d00 * p0[0] + d10 * m0[0] + d01 * p1[0] + d11 * m1[0],
                d00 * p0[1] + d10 * m0[1] + d01 * p1[1] + d11 * m1[1],
            ];
            // |dp| > 1e-12 · scale; the squared test settles the clear cases without hypot
            // (the same answer: a squared norm above 4× the squared threshold is a norm above
            // it whatever the rounding), hypot the rest.
            let (least, dp2) = (1e-12 * scale, dp[0] * dp[0] + dp[1] * dp[1]);
            if dp2 > 4.0 * least * least || dp[0].hypot(dp[1]) > least {
                let dir = (sign * dp[1]).atan2(sign * dp[0]);
                // Unwrap relative to the previous heading.
                let mut d = dir - heading;
                d -= (2.0 * PI) * ((d + PI) / (2.0 * PI)).floor();
                heading += d;
            }
            if let Some(q) = prev {
                length += (p[0] - q[0]).hypot(p[1] - q[1]);
            }
            prev = Some(p);
            pts.push([p[0], p[1], heading]);
            arc.push(length);
        }
    }
    let extra = s.goal.heading - heading;
    let count = pts.len().max(2) - 1;
    for (i, pt) in pts.iter_mut().enumerate() {
        let frac = if length > 0.0 {
            arc[i] / length
        } else {
            i as f64 / count as f64
        };
        pt[2] += extra * frac;
    }
    (Path { pts, arc }, extra.abs())
}

/// Waypoints that pass each obstacle lying near the straight start–goal segment on one side:
/// `side` +1 to the left of the direction of travel, −1 to the right. The start and the goal
/// are the first and last; empty when no obstacle is near the segment.
fn detour_waypoints(problem: &Problem, side: f64) -> Vec<[f64; 2]> {
    let s = problem.spec();
    let (p0, p1) = ([s.start.x, s.start.y], [s.goal.x, s.goal.y]);
    let len = (p1[0] - p0[0]).hypot(p1[1] - p0[1]);
    if len <= 0.0 {
        return Vec::new();
    }
    let d = [(p1[0] - p0[0]) / len, (p1[1] - p0[1]) / len];
    let n = [-d[1], d[0]];
    let mut vias: Vec<(f64, [f64; 2])> = s
        .obstacles
        .iter()
        .filter_map(|o| {
            let r = problem.inflated_radius(o);
            let rel = [o.x - p0[0], o.y - p0[1]];
            let along = rel[0] * d[0] + rel[1] * d[1];
            let across = rel[0] * n[0] + rel[1] * n[1];
            let near = across.abs() < DETOUR_REACH * r && along > -r && along < len + r;
            near.then(|| {
                let off = side * DETOUR_OFFSET * r;
                (along, [o.x + off * n[0], o.y + off * n[1]])
            })
        })
        .collect();
    if vias.is_empty() {
        return Vec::new();
    }
    vias.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut pts = vec![p0];
    pts.extend(vias.into_iter().map(|v| v.1));
    pts.push(p1);
    pts
}

/// An obstacle counts as near the segment when its centre is within this many inflated radii.
const DETOUR_REACH: f64 = 1.5;
/// Detour waypoints lie this many inflated radii from the obstacle's centre.
const DETOUR_OFFSET: f64 = 1.4;

/// Whether `problem` has obstacles near the straight start–goal segment, so that the
/// [`DETOURS`] apply.
pub fn detours_apply(problem: &Problem) -> bool {
    !detour_waypoints(problem, 1.0).is_empty()
}

/// The rest-to-rest guess at `pace` along the curve from the start through `point` to the goal,
/// driven the way the default guess is.
pub fn via(problem: &Problem, point: [f64; 2], pace: f64) -> Guess {
    let s = problem.spec();
    let (fwd, fwd_extra) = hermite(problem, false, TANGENT);
    let (rev, rev_extra) = hermite(problem, true, TANGENT);
    let reverse = (rev_extra, rev.length()) < (fwd_extra, fwd.length());
    let points = [[s.start.x, s.start.y], point, [s.goal.x, s.goal.y]];
    guess_along(problem, &spline(problem, &points, reverse, TANGENT).0, pace)
}

/// `g` driven `s` times slower along the same path: periods times s, wheel speeds over s,
/// accelerations over s².
pub fn stretch(g: &Guess, s: f64) -> Guess {
    Guess {
        x: g.x
            .iter()
            .map(|x| VecX::new(x[0], x[1], x[2], x[3] / s, x[4] / s))
            .collect(),
        u: g.u
            .iter()
            .map(|u| VecU::new(u[0] / (s * s), u[1] / (s * s), u[2] * s))
            .collect(),
        mu_init: g.mu_init,
    }
}

/// Turning on the spot from the start heading to the goal heading.
fn spin(problem: &Problem) -> Path {
    let s = problem.spec();
    let pts = (0..=SAMPLES)
        .map(|i| {
            let f = i as f64 / SAMPLES as f64;
            [
                s.start.x,
                s.start.y,
                s.start.heading + f * (s.goal.heading - s.start.heading),
            ]
        })
        .collect();
    Path {
        pts,
        arc: vec![0.0; SAMPLES + 1],
    }
}

/// Total absolute turning along the path.
fn turning(path: &Path) -> f64 {
    path.pts.windows(2).map(|w| (w[1][2] - w[0][2]).abs()).sum()
}

/// Curve parameter interval of the Hermite tangents, relative to the start–goal distance.
const TANGENT: f64 = 1.0;

/// The shape of a guessed path.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Shape {
    /// The Hermite curve in the direction needing the least extra rotation (the default).
    Preferred,
    /// The Hermite curve in the other direction.
    Other,
    /// The preferred direction with tangents of this relative length.
    Tangent(f64),
    /// The straight segment with the heading interpolated linearly, at rest at every sample.
    Straight,
    /// The straight segment with the wheels turning against each other at ±this speed (rad/s)
    /// in the states (not consistent with the dynamics).
    StraightSpin(f64),
    /// A spline passing the obstacles near the straight segment on the left (+1) or right (−1).
    Detour(f64),
}

/// How a guess is timed.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Timing {
    /// Rest-to-rest profile whose peak acceleration uses this fraction of the torque limit.
    Pace(f64),
    /// Uniform periods at this fraction of the way from the smallest to the largest period.
    Period(f64),
}

/// One recipe of the multi-start family: a path shape and a timing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Recipe {
    /// Name reported for the start that wins.
    pub name: &'static str,
    shape: Shape,
    timing: Timing,
}

const fn recipe(name: &'static str, shape: Shape, timing: Timing) -> Recipe {
    Recipe {
        name,
        shape,
        timing,
    }
}

/// The guesses of the multi-start family, in its order of preference (see
/// [`crate::search`]); the first is [`default_guess`]'s.
pub const RECIPES: &[Recipe] = &[
    recipe("hermite", Shape::Preferred, Timing::Pace(0.5)),
    recipe(
        "straight-spin",
        Shape::StraightSpin(0.1),
        Timing::Period(0.146),
    ),
    recipe("straight-rest", Shape::Straight, Timing::Period(0.246)),
    recipe("hermite-wide-slow", Shape::Tangent(1.6), Timing::Pace(0.2)),
    recipe("straight-rest-slow", Shape::Straight, Timing::Period(0.397)),
    recipe("hermite-tight-slow", Shape::Tangent(0.5), Timing::Pace(0.2)),
    recipe("hermite-slow", Shape::Preferred, Timing::Pace(0.2)),
    recipe("hermite-fast", Shape::Preferred, Timing::Pace(0.9)),
    recipe("straight-rest-paced", Shape::Straight, Timing::Pace(0.5)),
    recipe("hermite-reverse", Shape::Other, Timing::Pace(0.5)),
    recipe(
        "straight-spin-slow",
        Shape::StraightSpin(0.1),
        Timing::Period(0.246),
    ),
    recipe("hermite-moderate", Shape::Preferred, Timing::Pace(0.35)),
];

/// Guesses passing the obstacles on either side, which the multi-start runs first when
/// [`detours_apply`].
pub const DETOURS: [Recipe; 2] = [
    recipe("detour-left", Shape::Detour(1.0), Timing::Pace(0.5)),
    recipe("detour-right", Shape::Detour(-1.0), Timing::Pace(0.5)),
];

/// The default initial guess for `problem`.
pub fn default_guess(problem: &Problem) -> Guess {
    guess_from(problem, &RECIPES[0])
}

/// The guess a recipe gives for `problem`.
pub fn guess_from(problem: &Problem, recipe: &Recipe) -> Guess {
    let s = problem.spec();
    let dist = (s.goal.x - s.start.x).hypot(s.goal.y - s.start.y);
    if dist <= 1e-9 * (1.0 + s.start.x.abs().max(s.start.y.abs())) {
        return match recipe.timing {
            Timing::Pace(p) => guess_along(problem, &spin(problem), p),
            Timing::Period(_) => at_rest(problem, &spin(problem), recipe.timing, 0.0),
        };
    }
    let preferred = || {
        let (fwd, fwd_extra) = hermite(problem, false, TANGENT);
        let (rev, rev_extra) = hermite(problem, true, TANGENT);
        let key = |extra: f64, p: &Path| {
            (extra / PI).round() as i64 * 1_000_000 + (p.length() / dist * 1000.0) as i64
        };
        let reverse = key(rev_extra, &rev) < key(fwd_extra, &fwd);
        if reverse { (rev, true) } else { (fwd, false) }
    };
    let pace = match recipe.timing {
        Timing::Pace(p) => p,
        Timing::Period(_) => 0.5,
    };
    match recipe.shape {
        Shape::Preferred => guess_along(problem, &preferred().0, pace),
        Shape::Other => {
            let reverse = !preferred().1;
            guess_along(problem, &hermite(problem, reverse, TANGENT).0, pace)
        }
        Shape::Tangent(t) => {
            let reverse = preferred().1;
            guess_along(problem, &hermite(problem, reverse, t).0, pace)
        }
        Shape::Detour(side) => {
            let points = detour_waypoints(problem, side);
            if points.is_empty() {
                return guess_along(problem, &preferred().0, pace);
            }
            let reverse = preferred().1;
            guess_along(problem, &spline(problem, &points, reverse, TANGENT).0, pace)
        }
        Shape::Straight => at_rest(problem, &straight(problem), recipe.timing, 0.0),
        Shape::StraightSpin(w) => at_rest(problem, &straight(problem), recipe.timing, w),
    }
}

/// The straight segment from start to goal, heading interpolated linearly.
fn straight(problem: &Problem) -> Path {
    let s = problem.spec();
    let mut pts = Vec::with_capacity(SAMPLES + 1);
    let mut arc = Vec::with_capacity(SAMPLES + 1);
    let dist = (s.goal.x - s.start.x).hypot(s.goal.y - s.start.y);
    for i in 0..=SAMPLES {
        let f = i as f64 / SAMPLES as f64;
        pts.push([
            s.start.x + f * (s.goal.x - s.start.x),
            s.start.y + f * (s.goal.y - s.start.y),
            s.start.heading + f * (s.goal.heading - s.start.heading),
        ]);
        arc.push(f * dist);
    }
    Path { pts, arc }
}

/// States sampled along `path` at equal path fractions with the wheel speeds at (spin, −spin),
/// zero accelerations, and uniform periods.
fn at_rest(problem: &Problem, path: &Path, timing: Timing, spin: f64) -> Guess {
    let s = problem.spec();
    let n = s.steps;
    let ts = match timing {
        Timing::Pace(p) => uniform_period(problem, path, p),
        Timing::Period(f) => {
            s.sampling_period.min + f * (s.sampling_period.max - s.sampling_period.min)
        }
    };
    let mut x: Vec<VecX> = (0..=n)
        .map(|k| {
            let p = path.at(k as f64 / n as f64);
            VecX::new(p[0], p[1], p[2], spin, -spin)
        })
        .collect();
    x[0] = problem.initial_state();
    let u = vec![VecU::new(0.0, 0.0, ts); n];
    Guess {
        x,
        u,
        mu_init: None,
    }
}

/// The uniform period that drives `path` rest-to-rest with peak accelerations at `pace` times the
/// torque (and wheel-acceleration) limits and peak speeds within the wheel-speed limit.
fn uniform_period(problem: &Problem, path: &Path, pace: f64) -> f64 {
    let s = problem.spec();
    let robot = problem.robot();
    let (r, b) = (robot.r(), robot.b());
    let n = s.steps;
    let m = robot.M;
    let tau_lim = s.torque.max.min(-s.torque.min).abs().max(1e-6);
    let mut a_lin = tau_lim * r / (m[(0, 0)] + m[(0, 1)]).abs().max(1e-12);
    let mut a_rot = tau_lim * r / (b * (m[(0, 0)] - m[(0, 1)]).abs().max(1e-12));
    if let Some(acc) = s.wheel_acceleration {
        let u = acc.max.min(-acc.min);
        a_lin = a_lin.min(u * r);
        a_rot = a_rot.min(u * r / b);
    }
    let length = path.length();
    let rot = turning(path);
    // Peak acceleration of the profile is 2π·distance/T².
    let mut t_total = (2.0 * PI * length / (pace * a_lin))
        .sqrt()
        .max((2.0 * PI * rot / (pace * a_rot)).sqrt());
    if let Some(v) = s.wheel_speed {
        // Peak speed of the profile is 2·distance/T.
        let vmax = v.max.min(-v.min);
        if vmax > 0.0 {
            t_total = t_total
                .max(2.0 * length / (0.5 * vmax * r))
                .max(2.0 * rot / (0.5 * vmax * r / b));
        }
    }
    let (tmin, tmax) = (s.sampling_period.min, s.sampling_period.max);
    (t_total / n as f64)
        .clamp(tmin + 0.01 * (tmax - tmin), tmax - 0.01 * (tmax - tmin))
        .max(tmin)
}

/// Samples the rest-to-rest motion along `path` at uniform periods.
fn guess_along(problem: &Problem, path: &Path, pace: f64) -> Guess {
    let s = problem.spec();
    let robot = problem.robot();
    let (r, b) = (robot.r(), robot.b());
    let n = s.steps;
    let ts = uniform_period(problem, path, pace);
    let t_total = ts * n as f64;

    let sigma = |tau: f64| tau - (2.0 * PI * tau).sin() / (2.0 * PI);
    let sigma_dot = |tau: f64| (1.0 - (2.0 * PI * tau).cos()) / t_total;
    let h = 1e-4;
    let mut x = Vec::with_capacity(n + 1);
    for k in 0..=n {
        let tau = k as f64 / n as f64;
        let sg = sigma(tau);
        let p = path.at(sg);
        let (pa, pb) = (path.at((sg - h).max(0.0)), path.at((sg + h).min(1.0)));
        let dsg = ((sg + h).min(1.0) - (sg - h).max(0.0)).max(1e-300);
        let sd = sigma_dot(tau);
        let dheading = (pb[2] - pa[2]) / dsg * sd;
        // Signed speed: positive when moving along the heading.
        let along = ((pb[0] - pa[0]) * p[2].cos() + (pb[1] - pa[1]) * p[2].sin()) / dsg * sd;
        let (vr, vl) = ((along + b * dheading) / r, (along - b * dheading) / r);
        x.push(VecX::new(p[0], p[1], p[2], vr, vl));
    }
    rest_to_rest(problem, x, ts)
}

/// The guess of states `x` (N + 1 of them) at uniform periods `ts`, pinned to the start and to
/// the goal at rest, with the wheel accelerations of their speeds' differences.
fn rest_to_rest(problem: &Problem, mut x: Vec<VecX>, ts: f64) -> Guess {
    let (s, n) = (problem.spec(), x.len() - 1);
    x[0] = problem.initial_state();
    x[n] = VecX::new(s.goal.x, s.goal.y, s.goal.heading, 0.0, 0.0);
    let u = (0..n)
        .map(|k| {
            VecU::new(
                (x[k + 1][3] - x[k][3]) / ts,
                (x[k + 1][4] - x[k][4]) / ts,
                ts,
            )
        })
        .collect();
    Guess {
        x,
        u,
        mu_init: None,
    }
}

/// The position at time `t` on `way`, (t, x, y) points in time order, linear between them
/// and held at its ends.
pub fn position_on(way: &[[f64; 3]], t: f64) -> [f64; 2] {
    let i = way.partition_point(|w| w[0] <= t);
    if i == 0 {
        return [way[0][1], way[0][2]];
    }
    if i == way.len() {
        return [way[i - 1][1], way[i - 1][2]];
    }
    let (p, q) = (way[i - 1], way[i]);
    let f = (t - p[0]) / (q[0] - p[0]);
    [p[1] + f * (q[1] - p[1]), p[2] + f * (q[2] - p[2])]
}

/// Largest constraint violation of a warm start's re-simulated controls for which it starts
/// with the warm barrier ([`crate::solver::ipm::WARM_MU_INIT`]): a guess that meets the
/// constraints this closely is near a solution; any other (a robot left at rest, say) starts
/// with a cold start's barrier from its point, as the tiny warm barrier would stall there.
pub const WARM_VIOLATION: f64 = 1e-4;

/// A warm start from a previous plan's controls `u` and periods `ts` (N of each). The states are
/// `states` (x, y, φ, v_R, v_L per sample, N+1 of them) when given, else the re-simulation of the
/// controls from the problem's start. The caller has checked the lengths.
pub fn warm(problem: &Problem, u: &[[f64; 2]], ts: &[f64], states: Option<&[[f64; 5]]>) -> Guess {
    let ev = crate::simulate::evaluate(problem, u, ts);
    let mu =
        (ev.constraint_violation <= WARM_VIOLATION).then_some(crate::solver::ipm::WARM_MU_INIT);
    let simulated: Vec<[f64; 5]>;
    let states = match states {
        Some(st) => st,
        None => {
            simulated = ev
                .trajectory
                .iter()
                .map(|s| [s.state[0], s.state[1], s.state[2], s.state[5], s.state[6]])
                .collect();
            &simulated
        }
    };
    warm_at(problem, u, ts, states, mu)
}

/// A guess of controls `u`, periods `ts` and their `states` with initial barrier `mu_init`, for a
/// caller that knows how near a solution they are (a plan of the same or a neighbouring problem).
pub fn warm_at(
    problem: &Problem,
    u: &[[f64; 2]],
    ts: &[f64],
    states: &[[f64; 5]],
    mu_init: Option<f64>,
) -> Guess {
    let n = problem.spec().steps;
    let mut x: Vec<VecX> = states.iter().map(|s| VecX::from_column_slice(s)).collect();
    if let Some(first) = x.first_mut() {
        *first = problem.initial_state();
    }
    let u = (0..n)
        .map(|k| {
            let c = u.get(k).copied().unwrap_or([0.0, 0.0]);
            VecU::new(c[0], c[1], ts.get(k).copied().unwrap_or(1.0))
        })
        .collect();
    Guess { x, u, mu_init }
}

/// A guess that follows the timed way `way` ((t, x, y) points from the start, at its start
/// time, to the goal) with uniform periods: the heading along the motion (kept while the robot
/// waits), corrected linearly to end at φ_F, and the wheel speeds and accelerations of the
/// samples' differences.
pub fn timed(problem: &Problem, way: &[[f64; 3]]) -> Guess {
    let s = problem.spec();
    let n = s.steps;
    let robot = problem.robot();
    let (r, b) = (robot.r(), robot.b());
    let (t0, t1) = (way[0][0], way[way.len() - 1][0]);
    let (tmin, tmax) = (s.sampling_period.min, s.sampling_period.max);
    let ts = ((t1 - t0) / n as f64).clamp(tmin, tmax);
    let pts: Vec<[f64; 2]> = (0..=n)
        .map(|k| position_on(way, t0 + k as f64 * ts))
        .collect();
    let mut heading = vec![s.start.heading; n + 1];
    for k in 1..=n {
        let (dx, dy) = (pts[k][0] - pts[k - 1][0], pts[k][1] - pts[k - 1][1]);
        heading[k] = if dx.hypot(dy) > 1e-9 {
            let a = dy.atan2(dx);
            let prev = heading[k - 1];
            prev + (a - prev + PI).rem_euclid(2.0 * PI) - PI
        } else {
            heading[k - 1]
        };
    }
    let fix = s.goal.heading - heading[n];
    for (k, h) in heading.iter_mut().enumerate() {
        *h += fix * k as f64 / n as f64;
    }
    let x: Vec<VecX> = (0..=n)
        .map(|k| {
            let (a, c) = (k.saturating_sub(1), (k + 1).min(n));
            let dt = (c - a) as f64 * ts;
            let (dx, dy) = (pts[c][0] - pts[a][0], pts[c][1] - pts[a][1]);
            let along = (dx * heading[k].cos() + dy * heading[k].sin()) / dt;
            let turn = (heading[c] - heading[a]) / dt;
            VecX::new(
                pts[k][0],
                pts[k][1],
                heading[k],
                (along + b * turn) / r,
                (along - b * turn) / r,
            )
        })
        .collect();
    rest_to_rest(problem, x, ts)
}
