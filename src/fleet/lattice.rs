//! A robot's way among the robots planned before it, found by a search in space and time: the
//! guess for a robot whose straight and detour guesses all come too near another. The robot
//! moves on a square lattice through its start, one cell (or one diagonal) per time step or
//! waits, and keeps the separation from every other robot at each half step; the earliest
//! arrival at its goal that no other robot passes again wins (A* on cells and steps).
use crate::guess::position_on as position;
use crate::problem::Problem;
use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};

/// Lattice cells per separation.
const CELLS_PER_SEPARATION: f64 = 4.0;

/// Most cells of the lattice on a side.
const MAX_SIDE: usize = 160;

/// Most time steps of a way.
const MAX_STEPS: usize = 600;

/// Most states the search reaches (each a few bytes) before it gives up.
const MAX_STATES: usize = 400_000;

/// How much farther than the separation the way keeps from the others (a fraction of it), for
/// what the robot's motion may stray from the lattice's corners.
const MARGIN: f64 = 0.02;

/// The occupied cells at each half step, computed as the search reaches them.
struct Occupancy<'a> {
    others: &'a [&'a [[f64; 3]]],
    statics: Vec<[f64; 3]>,
    fixed: Vec<u64>,
    origin: [f64; 2],
    low: [i64; 2],
    side: [usize; 2],
    cell: f64,
    t0: f64,
    dt: f64,
    reach: f64,
    halves: Vec<Option<Vec<u64>>>,
}

impl Occupancy<'_> {
    fn index(&self, c: [i64; 2]) -> Option<usize> {
        let (i, j) = (c[0] - self.low[0], c[1] - self.low[1]);
        (i >= 0 && j >= 0 && (i as usize) < self.side[0] && (j as usize) < self.side[1])
            .then(|| i as usize * self.side[1] + j as usize)
    }

    fn at(&self, c: [i64; 2]) -> [f64; 2] {
        [
            self.origin[0] + c[0] as f64 * self.cell,
            self.origin[1] + c[1] as f64 * self.cell,
        ]
    }

    /// Marks the cells within `reach` of (x, y) in `bits`.
    fn mark(&self, bits: &mut [u64], x: f64, y: f64, reach: f64) {
        let n = (reach / self.cell).ceil() as i64;
        let ci = ((x - self.origin[0]) / self.cell).round() as i64;
        let cj = ((y - self.origin[1]) / self.cell).round() as i64;
        let (i0, j0) = (self.low[0], self.low[1]);
        let (i1, j1) = (i0 + self.side[0] as i64 - 1, j0 + self.side[1] as i64 - 1);
        for i in (ci - n).max(i0)..=(ci + n).min(i1) {
            for j in (cj - n).max(j0)..=(cj + n).min(j1) {
                let p = self.at([i, j]);
                if (p[0] - x).hypot(p[1] - y) < reach
                    && let Some(k) = self.index([i, j])
                {
                    bits[k / 64] |= 1 << (k % 64);
                }
            }
        }
    }

    /// Whether cell `c` is free at half step `half`.
    fn free(&mut self, c: [i64; 2], half: usize) -> bool {
        let Some(k) = self.index(c) else {
            return false;
        };
        if half >= self.halves.len() {
            self.halves.resize(half + 1, None);
        }
        if self.halves[half].is_none() {
            let mut bits = self.fixed.clone();
            let t = self.t0 + half as f64 * 0.5 * self.dt;
            for m in self.others {
                let p = position(m, t);
                self.mark(&mut bits, p[0], p[1], self.reach);
            }
            self.halves[half] = Some(bits);
        }
        self.halves[half]
            .as_ref()
            .is_some_and(|b| b[k / 64] & (1 << (k % 64)) == 0)
    }
}

/// The way of `problem`'s robot from its start (at its start time) to its goal among the
/// motions `others` ((t, x, y) samples, held at their ends), keeping `separation` from each, at
/// `speed` (m/s) along the lattice: its (t, x, y) points, one per time step, or `None` when the
/// search finds none within its bounds.
pub(super) fn way(
    problem: &Problem,
    others: &[&[[f64; 3]]],
    separation: f64,
    speed: f64,
) -> Option<Vec<[f64; 3]>> {
    let spec = problem.spec();
    if !(speed > 0.0 && separation > 0.0) {
        return None;
    }
    let (start, goal) = ([spec.start.x, spec.start.y], [spec.goal.x, spec.goal.y]);
    let statics: Vec<[f64; 3]> = spec
        .obstacles
        .iter()
        .map(|o| [o.x, o.y, o.radius + spec.clearance])
        .collect();
    // The lattice covers every point of the start, the goal and the others' motions, with two
    // separations to spare on every side.
    let mut lo = [start[0].min(goal[0]), start[1].min(goal[1])];
    let mut hi = [start[0].max(goal[0]), start[1].max(goal[1])];
    for m in others {
        for s in m.iter() {
            lo = [lo[0].min(s[1]), lo[1].min(s[2])];
            hi = [hi[0].max(s[1]), hi[1].max(s[2])];
        }
    }
    let pad = 2.0 * separation;
    let span = (hi[0] - lo[0]).max(hi[1] - lo[1]) + 2.0 * pad;
    let cell = (separation / CELLS_PER_SEPARATION).max(span / MAX_SIDE as f64);
    let low = [
        ((lo[0] - pad - start[0]) / cell).floor() as i64,
        ((lo[1] - pad - start[1]) / cell).floor() as i64,
    ];
    let high = [
        ((hi[0] + pad - start[0]) / cell).ceil() as i64,
        ((hi[1] + pad - start[1]) / cell).ceil() as i64,
    ];
    let side = [
        (high[0] - low[0] + 1) as usize,
        (high[1] - low[1] + 1) as usize,
    ];
    let dt = cell / speed;
    let horizon = spec.steps as f64 * spec.sampling_period.max;
    let steps = ((horizon / dt).floor() as usize).min(MAX_STEPS);
    let reach = separation * (1.0 + MARGIN);
    let mut occ = Occupancy {
        others,
        statics,
        origin: start,
        low,
        side,
        cell,
        t0: spec.start_time,
        dt,
        reach,
        fixed: Vec::new(),
        halves: Vec::new(),
    };
    let mut fixed = vec![0u64; (side[0] * side[1]).div_ceil(64)];
    for o in &occ.statics {
        occ.mark(&mut fixed, o[0], o[1], o[2]);
    }
    occ.fixed = fixed;
    let target = [
        ((goal[0] - start[0]) / cell).round() as i64,
        ((goal[1] - start[1]) / cell).round() as i64,
    ];
    // The first step from which no other comes near the goal again.
    let clear_from = others
        .iter()
        .filter_map(|m| {
            m.iter()
                .rposition(|s| (s[1] - goal[0]).hypot(s[2] - goal[1]) < reach)
                .map(|i| m.get(i + 1).map_or(m[i][0], |s| s[0]))
        })
        .fold(spec.start_time, f64::max);
    let arrive = ((clear_from - spec.start_time) / dt).ceil().max(0.0) as usize;
    let h = |c: [i64; 2], k: usize| -> usize {
        let d = (c[0] - target[0])
            .unsigned_abs()
            .max((c[1] - target[1]).unsigned_abs());
        (d as usize).max(arrive.saturating_sub(k))
    };
    // Each state reached, by step and cell index, with the move that reached it.
    let cells = (side[0] * side[1]) as u64;
    let key =
        |c: [i64; 2], k: usize, occ: &Occupancy| occ.index(c).map(|i| k as u64 * cells + i as u64);
    let mut parent: HashMap<u64, u8> = HashMap::new();
    let mut queue = BinaryHeap::new();
    let origin = [0i64, 0i64];
    queue.push(Reverse((h(origin, 0), 0usize, origin)));
    parent.insert(key(origin, 0, &occ)?, 4);
    while let Some(Reverse((_, k, c))) = queue.pop() {
        if c == target && k >= arrive {
            let w = trace(&parent, c, k, &occ, goal, cells);
            return Some(shortcut(&w, &occ));
        }
        if k >= steps || parent.len() > MAX_STATES {
            continue;
        }
        for m in 0..9u8 {
            let n = [c[0] + m as i64 / 3 - 1, c[1] + m as i64 % 3 - 1];
            let Some(kn) = key(n, k + 1, &occ) else {
                continue;
            };
            if parent.contains_key(&kn) {
                continue;
            }
            let mid = 2 * k + 1;
            if !(occ.free(n, 2 * k + 2) && occ.free(n, mid) && occ.free(c, mid)) {
                continue;
            }
            parent.insert(kn, m);
            queue.push(Reverse((k + 1 + h(n, k + 1), k + 1, n)));
        }
    }
    None
}

/// The way to cell `c` at step `k` as (t, x, y) points, the last moved onto the goal itself.
fn trace(
    parent: &HashMap<u64, u8>,
    mut c: [i64; 2],
    mut k: usize,
    occ: &Occupancy,
    goal: [f64; 2],
    cells: u64,
) -> Vec<[f64; 3]> {
    let mut out = Vec::with_capacity(k + 1);
    loop {
        let p = occ.at(c);
        out.push([occ.t0 + k as f64 * occ.dt, p[0], p[1]]);
        if k == 0 {
            break;
        }
        let i = occ.index(c).map_or(0, |i| i as u64);
        let m = parent.get(&(k as u64 * cells + i)).copied().unwrap_or(4);
        c = [c[0] - (m as i64 / 3 - 1), c[1] - (m as i64 % 3 - 1)];
        k -= 1;
    }
    out.reverse();
    if let Some(last) = out.last_mut() {
        (last[1], last[2]) = (goal[0], goal[1]);
    }
    out
}

/// Whether the robot moving at constant velocity from `a` to `b` ((t, x, y) each) keeps the
/// occupancy's reach from every other robot and obstacle, checked at quarter steps, each check
/// taken from `budget`; `false` once that is spent.
fn clear(a: [f64; 3], b: [f64; 3], occ: &Occupancy, budget: &mut usize) -> bool {
    let quarters = (((b[0] - a[0]) / occ.dt) * 4.0).ceil().max(1.0) as usize;
    (1..=quarters).all(|q| {
        let Some(left) = budget.checked_sub(1) else {
            return false;
        };
        *budget = left;
        let f = q as f64 / quarters as f64;
        let t = a[0] + f * (b[0] - a[0]);
        let (x, y) = (a[1] + f * (b[1] - a[1]), a[2] + f * (b[2] - a[2]));
        occ.others.iter().all(|m| {
            let p = position(m, t);
            (p[0] - x).hypot(p[1] - y) >= occ.reach
        }) && occ
            .statics
            .iter()
            .all(|o| (o[0] - x).hypot(o[1] - y) >= o[2])
    })
}

/// Most instants [`shortcut`] checks, each against every other robot and obstacle.
const SHORTCUT_CHECKS: usize = 200_000;

/// `way` with as many of its points left out as keep it clear ([`clear`]): from each point kept,
/// straight on to the farthest point it can reach, within [`SHORTCUT_CHECKS`].
fn shortcut(way: &[[f64; 3]], occ: &Occupancy) -> Vec<[f64; 3]> {
    let mut budget = SHORTCUT_CHECKS;
    let mut out = vec![way[0]];
    let mut i = 0;
    while i + 1 < way.len() {
        let j = (i + 2..way.len())
            .rev()
            .find(|&j| clear(way[i], way[j], occ, &mut budget))
            .unwrap_or(i + 1);
        out.push(way[j]);
        i = j;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::{Pose, ProblemSpec};

    fn problem(goal: [f64; 2]) -> Problem {
        Problem::new(ProblemSpec {
            goal: Pose {
                x: goal[0],
                y: goal[1],
                heading: 0.0,
            },
            ..Default::default()
        })
        .unwrap()
    }

    /// A robot driven from `a` to `b` over `duration` s from t = 0, sampled every 10 ms.
    fn driven(a: [f64; 2], b: [f64; 2], duration: f64) -> Vec<[f64; 3]> {
        let n = (duration / 0.01).round() as usize;
        (0..=n)
            .map(|k| {
                let f = k as f64 / n as f64;
                [
                    f * duration,
                    a[0] + f * (b[0] - a[0]),
                    a[1] + f * (b[1] - a[1]),
                ]
            })
            .collect()
    }

    #[test]
    fn a_way_past_a_robot_crossing_its_line_keeps_the_separation() {
        let p = problem([8.0, 0.0]);
        // The other robot crosses (4, 0) at t = 4 s, when this one would be there at 1 m/s.
        let other = driven([4.0, -4.0], [4.0, 4.0], 8.0);
        let w = way(&p, &[&other], 2.0, 1.0).expect("a way round the crossing robot");
        assert_eq!(w[0], [0.0, 0.0, 0.0]);
        let last = w[w.len() - 1];
        assert_eq!((last[1], last[2]), (8.0, 0.0));
        assert!(w.windows(2).all(|p| p[1][0] > p[0][0]), "times increase");
        // Every 10 ms, within what the lattice's corners may cut (the solve makes it exact).
        let end = last[0].max(8.0);
        let least = (0..=(end / 0.01).ceil() as usize)
            .map(|k| {
                let t = k as f64 * 0.01;
                let (a, b) = (position(&w, t), position(&other, t));
                (a[0] - b[0]).hypot(a[1] - b[1])
            })
            .fold(f64::INFINITY, f64::min);
        assert!(least >= 1.98, "the way comes within {least} m");
    }

    #[test]
    fn a_way_goes_round_a_fixed_obstacle_on_its_line() {
        let mut spec = problem([8.0, 0.0]).spec().clone();
        spec.obstacles = vec![crate::problem::Obstacle {
            x: 4.0,
            y: 0.0,
            radius: 1.0,
        }];
        let p = Problem::new(spec).unwrap();
        let other = driven([20.0, 20.0], [20.0, 21.0], 1.0);
        let w = way(&p, &[&other], 2.0, 1.0).expect("a way round the obstacle");
        let reach = 1.0 + p.spec().clearance;
        let end = w[w.len() - 1][0];
        for k in 0..=(end / 0.01).ceil() as usize {
            let a = position(&w, k as f64 * 0.01);
            let d = (a[0] - 4.0).hypot(a[1]);
            assert!(d >= reach - 0.02, "{d} m from the obstacle's centre");
        }
    }

    #[test]
    fn a_goal_another_robot_parks_on_has_no_way() {
        let p = problem([8.0, 0.0]);
        let other = driven([8.0, 6.0], [8.0, 1.0], 5.0);
        assert!(way(&p, &[&other], 2.0, 1.0).is_none());
    }

    #[test]
    fn a_timed_guess_follows_its_way_in_equal_periods() {
        let p = problem([8.0, 0.0]);
        let other = driven([4.0, -4.0], [4.0, 4.0], 8.0);
        let w = way(&p, &[&other], 2.0, 1.0).unwrap();
        let g = crate::guess::timed(&p, &w);
        let n = p.spec().steps;
        let ts = g.u[0][2];
        assert!((ts * n as f64 - w[w.len() - 1][0]).abs() < 1e-9);
        assert!(g.u.iter().all(|u| u[2] == ts));
        for (k, x) in g.x.iter().enumerate() {
            let at = position(&w, k as f64 * ts);
            assert!((x[0] - at[0]).hypot(x[1] - at[1]) < 1e-9, "sample {k}");
        }
        assert_eq!(g.x[n][2], 0.0, "ends at the goal heading");
    }
}
