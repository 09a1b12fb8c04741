//! Fleets: plans for several robots that never come closer than a separation, by prioritised
//! planning. The robots are planned one at a time in their order ([`order`]); each treats the
//! plans already made as moving obstacles ([`crate::problem::MovingObstacle`]) of radius
//! separation − clearance, so that its centre keeps `separation` from theirs, and arrives only
//! once none of them passes its goal again. A robot boxed in by them, whose solves from its
//! straight and detour guesses do not converge, starts again from a way found by a search in
//! space and time among them ([`lattice`]). A robot whose solve does not converge is moved to
//! the front and the fleet planned again in that order, up to [`MAX_ORDERS`] orders; so is the
//! first robot with a plan feasible only, for [`PROVING_ORDERS`] more orders after the first
//! that planned every robot. When every order fails, one more keeps a plan found along a way
//! that is feasible only. The answer is the attempt that planned the most robots, of those the
//! one with the most optimal plans. The plans are checked pair by pair on their accurately
//! integrated motions every [`CHECK_PERIOD`].
use crate::plan::{self, Plan};
use crate::problem::{MovingObstacle, Problem, ProblemError, ProblemSpec, Waypoint};
use crate::reference::reference;
use crate::search::{self, Strategy};
use crate::solver::{Settings, Status};
use guesses::{guesses, solve_from};
use rayon::prelude::*;
use std::time::Instant;

mod guesses;
mod lattice;
mod pairs;
#[cfg(test)]
mod tests;
use pairs::{closest, closest_pair, nearest_to};

/// Robots within this many separations of a way found in space and time are obstacles of the
/// solve that starts from it.
const WAY_NEAR: f64 = 1.2;

/// Most robots in one fleet by default.
pub const DEFAULT_MAX_ROBOTS: usize = 32;

/// Orders tried at most: the priority order, then each time with the robot that failed first
/// (or, once an order planned every robot, the first whose plan is feasible only).
pub const MAX_ORDERS: usize = 8;

/// Orders tried at most after the first that planned every robot but not every plan optimal.
pub const PROVING_ORDERS: usize = 2;

/// The resolution of the separation check on the accurately integrated motions (s).
pub const CHECK_PERIOD: f64 = 0.01;

/// How much farther than the separation each robot keeps from the paths of the others, beyond
/// the most their motion strays from those paths between path points (m): what the obstacle
/// clearance check between samples may leave ([`crate::search::MARGIN_TOLERANCE`]), ten times.
pub const SEPARATION_SLACK: f64 = 1e-5;

/// One robot of a fleet: its problem alone (start, goal, robot, the shared settings) and its
/// priority.
#[derive(Debug, Clone)]
pub struct Member {
    /// The robot's problem without the other robots.
    pub spec: ProblemSpec,
    /// Higher is planned earlier.
    pub priority: i64,
}

/// Where two robots come closer than the separation, or where a robot that found no plan comes
/// closest to another.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Conflict {
    /// The robots, by their index in the fleet, `a` < `b`.
    pub a: usize,
    /// See `a`.
    pub b: usize,
    /// When they are closest (s, on the plans' clock).
    pub t: f64,
    /// Their distance then (m).
    pub distance: f64,
}

/// How a fleet's planning ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FleetStatus {
    /// Every plan optimal, and every pair keeps the separation.
    Optimal,
    /// Every plan meets its constraints and every pair keeps the separation, but not every plan
    /// is proven optimal.
    Feasible,
    /// Two robots come closer than the separation, or some robot has no plan among those
    /// planned before it in every order tried; [`FleetPlan::conflict`] says where.
    Conflict,
    /// The budget ran out before every robot had a plan.
    TimeLimit,
    /// Some robot has no plan even alone (its own status says why).
    Failed,
}

/// A fleet's plans and how they keep apart.
#[derive(Debug, Clone)]
pub struct FleetPlan {
    /// How planning ended.
    pub status: FleetStatus,
    /// The plans, in the fleet's order (`None` for a robot not planned).
    pub plans: Vec<Option<Plan>>,
    /// The order of the attempt answered (the last, or the one that planned the most robots when
    /// every order failed), by index.
    pub order: Vec<usize>,
    /// Orders tried.
    pub attempts: usize,
    /// The least distance between two robots' centres on the check (m); `None` with fewer than
    /// two plans.
    pub min_separation: Option<f64>,
    /// With [`FleetStatus::Conflict`], the pair behind it: the closest pair when it is too close,
    /// or the robot that found no plan and the robot its best attempt came closest to.
    pub conflict: Option<Conflict>,
}

/// What [`plan_fleet`] tells its caller as it goes.
pub enum Progress<'a> {
    /// Robot `index` has a plan in this attempt.
    Planned(usize, &'a Plan),
    /// The plans so far are dropped: the fleet is planned again in this order.
    Restart(&'a [usize]),
}

/// The planning order: higher priority first. Among robots of equal priority, a robot whose
/// start lies on another's path alone (within the separation), or on whose path alone another's
/// goal lies, goes before that other, so that it leaves before the other comes and the other
/// parks after it has passed; where these rules go round in a circle, and otherwise, the fleet's
/// order. `alone` holds each robot's motion alone, (t, x, y) samples.
pub fn order(members: &[Member], alone: &[Vec<[f64; 3]>], separation: f64) -> Vec<usize> {
    let n = members.len();
    let near = |p: [f64; 2], m: &[[f64; 3]]| {
        m.iter()
            .any(|s| (s[1] - p[0]).powi(2) + (s[2] - p[1]).powi(2) < separation * separation)
    };
    let start = |i: usize| [members[i].spec.start.x, members[i].spec.start.y];
    let goal = |i: usize| [members[i].spec.goal.x, members[i].spec.goal.y];
    // before[a][b]: a should be planned before b.
    let before = |a: usize, b: usize| {
        a != b
            && members[a].priority == members[b].priority
            && alone.len() == n
            && (near(start(a), &alone[b]) || near(goal(b), &alone[a]))
    };
    let mut waiting: Vec<usize> = (0..n).collect();
    waiting.sort_by_key(|&i| std::cmp::Reverse(members[i].priority));
    let mut order = Vec::with_capacity(n);
    while !waiting.is_empty() {
        // The first waiting robot no other waiting robot should precede, or the first at all.
        let pick = waiting
            .iter()
            .position(|&b| !waiting.iter().any(|&a| before(a, b) && !before(b, a)))
            .unwrap_or(0);
        order.push(waiting.remove(pick));
    }
    order
}

/// The pace of the ways found in space and time: this fraction of the robots' median average
/// speed alone.
const WAY_PACE: f64 = 0.8;

/// [`WAY_PACE`] times the median of the robots' average speeds alone (motions as (t, x, y)),
/// over those that move.
fn way_speed(alone: &[Vec<[f64; 3]>]) -> f64 {
    let mut speeds: Vec<f64> = alone
        .iter()
        .filter_map(|m| {
            let length: f64 = m
                .windows(2)
                .map(|w| (w[1][1] - w[0][1]).hypot(w[1][2] - w[0][2]))
                .sum();
            let time = m.last()?[0] - m.first()?[0];
            (length > 0.0 && time > 0.0).then(|| length / time)
        })
        .collect();
    speeds.sort_by(f64::total_cmp);
    speeds.get(speeds.len() / 2).map_or(0.0, |v| WAY_PACE * v)
}

/// The continuous motion of `plan` every [`CHECK_PERIOD`], on its clock: (t, x, y).
pub fn motion(problem: &Problem, plan: &Plan) -> Vec<[f64; 3]> {
    reference(problem, plan, CHECK_PERIOD)
        .iter()
        .map(|s| [s.t, s.state[0], s.state[1]])
        .collect()
}

/// `motion` as a path of at most [`crate::problem::MAX_PATH_POINTS`] points, and the most the
/// motion strays from it (m).
fn path_of(motion: &[[f64; 3]]) -> (Vec<Waypoint>, f64) {
    let most = crate::problem::MAX_PATH_POINTS - 1;
    let stride = motion.len().div_ceil(most).max(1);
    let mut idx: Vec<usize> = (0..motion.len()).step_by(stride).collect();
    if idx.last() != Some(&(motion.len() - 1)) {
        idx.push(motion.len() - 1);
    }
    let mut stray: f64 = 0.0;
    for w in idx.windows(2) {
        let (a, b) = (motion[w[0]], motion[w[1]]);
        for m in &motion[w[0]..w[1]] {
            let f = (m[0] - a[0]) / (b[0] - a[0]);
            let (x, y) = (a[1] + f * (b[1] - a[1]), a[2] + f * (b[2] - a[2]));
            stray = stray.max((m[1] - x).hypot(m[2] - y));
        }
    }
    let path = idx
        .iter()
        .map(|&i| Waypoint {
            t: motion[i][0],
            x: motion[i][1],
            y: motion[i][2],
        })
        .collect();
    (path, stray)
}

/// Rounds of adding the robots a plan turns out to come near to the robots it keeps clear of.
const NEAR_ROUNDS: usize = 8;

/// `spec` with the robots `near` (indices into `paths`) as moving obstacles besides its own,
/// arriving only once none of them comes near its goal again ([`clear_of_goal`]).
fn among(spec: &ProblemSpec, paths: &[Option<MovingObstacle>], near: &[usize]) -> ProblemSpec {
    let mut spec = spec.clone();
    let others: Vec<MovingObstacle> = near.iter().filter_map(|&j| paths[j].clone()).collect();
    spec.arrive_after = clear_of_goal(&spec, &others);
    spec.moving_obstacles.extend(others);
    spec
}

/// The time after which no obstacle of `others` comes within its radius and the clearance of
/// any goal position the tolerance allows: a robot that arrives earlier would stand in its way
/// (`None` when none ever does).
fn clear_of_goal(spec: &ProblemSpec, others: &[MovingObstacle]) -> Option<f64> {
    let (gx, gy) = (spec.goal.x, spec.goal.y);
    let slack = spec.tol_position * std::f64::consts::SQRT_2;
    let mut last: Option<f64> = None;
    for o in others {
        let reach = o.radius + spec.clearance + slack;
        let near = |w: &Waypoint| (w.x - gx).hypot(w.y - gy) < reach;
        // The first point after the last one near the goal: clear from then on (the path is
        // sampled every 10 ms, finer than the robot could come and go between two points).
        if let Some(i) = o.path.iter().rposition(near) {
            let after = o.path.get(i + 1).map_or(o.path[i].t, |w| w.t);
            last = Some(last.map_or(after, |l: f64| l.max(after)));
        }
    }
    last
}

/// Robot `i`'s plan among the robots planned before it (`planned`, with their motions and
/// paths), from its plan alone and that plan's motion: its plan alone when that keeps the
/// separation, otherwise the plan of its problem with the robots it comes near as moving
/// obstacles, from [`guesses`] about its last plan, adding the robots that plan comes near
/// until it comes near no other. The plan is reported as a plan of the problem with
/// every robot planned before it (an obstacle it keeps clear of is an inactive constraint
/// there), with the robots it was planned among; a plan that did not converge says so. A
/// `lenient` attempt keeps a feasible plan from a way over an unfinished one from the guesses.
fn plan_among(
    member: &Member,
    (alone, mine): (&Plan, &[[f64; 3]]),
    motions: &[Option<Vec<[f64; 3]>>],
    paths: &[Option<MovingObstacle>],
    planned: &[usize],
    (separation, speed): (f64, f64),
    (settings, lenient): (&Settings, bool),
) -> Result<(Problem, Plan, Vec<usize>), ProblemError> {
    let full = Problem::new(among(&member.spec, paths, planned))?;
    let others = |js: &[usize]| -> Vec<&[[f64; 3]]> {
        js.iter().filter_map(|&j| motions[j].as_deref()).collect()
    };
    // The robots of `js` that motion `m` comes within `within` of.
    let within_of = |m: &[[f64; 3]], js: &[usize], within: f64| -> Vec<usize> {
        js.iter()
            .copied()
            .filter(|&j| {
                motions[j]
                    .as_deref()
                    .is_some_and(|o| closest(m, o).1 < within)
            })
            .collect()
    };
    let mut near = within_of(mine, planned, separation);
    if near.is_empty() {
        return Ok((full.clone(), settle(&full, alone, settings), near));
    }
    let mut plan = alone.clone();
    let mut way: Option<Option<Vec<[f64; 3]>>> = None;
    for _ in 0..NEAR_ROUNDS {
        let mut problem = Problem::new(among(&member.spec, paths, &near))?;
        let tries = guesses(&problem, &plan, &others(&near), separation);
        let mut p = solve_from(&problem, tries, settings, false);
        if !p
            .as_ref()
            .is_some_and(|p| plan::converged(&problem, p.status))
        {
            // Boxed in: a way found in space and time among all the robots planned before,
            // with every robot it passes near as an obstacle.
            let w =
                way.get_or_insert_with(|| lattice::way(&full, &others(planned), separation, speed));
            if let Some(w) = w {
                let mut close = within_of(w, planned, WAY_NEAR * separation);
                close.retain(|j| !near.contains(j));
                near.extend(close);
                let wide = Problem::new(among(&member.spec, paths, &near))?;
                let q = solve_from(&wide, vec![crate::guess::timed(&wide, w)], settings, true);
                // The way's plan wins when it converged; when `lenient`, also when it is
                // feasible and the guesses' plan is not.
                let feasible =
                    |p: &Option<Plan>| p.as_ref().is_some_and(|p| p.status == Status::Feasible);
                if q.as_ref().is_some_and(|q| plan::converged(&wide, q.status))
                    || p.is_none()
                    || (lenient && feasible(&q) && !feasible(&p))
                {
                    (problem, p) = (wide, q);
                }
            }
        }
        let Some(p) = p else { break };
        // A feasible plan (stopped at its iteration limit) is kept clear of the robots it
        // comes near as a converged one is; its round's guesses start from it.
        let usable = plan::converged(&problem, p.status) || p.status == Status::Feasible;
        plan = p;
        if !usable {
            break;
        }
        let more: Vec<usize> = within_of(&motion(&problem, &plan), planned, separation)
            .into_iter()
            .filter(|j| !near.contains(j))
            .collect();
        if more.is_empty() {
            break;
        }
        near.extend(more);
    }
    Ok((full.clone(), settle(&full, &plan, settings), near))
}

/// `plan` re-evaluated as a plan of `full` (the problem with every robot planned before), its
/// status kept only if it meets `full`'s constraints (to `settings`' tolerance) and keeps
/// clear of every obstacle between the samples.
fn settle(full: &Problem, plan: &Plan, settings: &Settings) -> Plan {
    let mut p = plan::with_fidelity(full, plan::re_evaluated(full, plan));
    let clear = p
        .obstacle_margin
        .is_none_or(|m| m >= -search::MARGIN_TOLERANCE)
        && p.solver.constraint_violation <= settings.tolerance.max(1e-8);
    if matches!(p.status, Status::Optimal | Status::Feasible) && !clear {
        p.status = Status::NumericalError;
    }
    p
}

/// A robot's plan as an attempt made it: the plan, its motion, the robots it was planned
/// among with the versions of their plans, and its own version.
#[derive(Debug, Clone)]
struct Made {
    plan: Plan,
    motion: Vec<[f64; 3]>,
    against: Vec<(usize, u64)>,
    version: u64,
}

/// What every attempt shares: the robots, their problems and plans alone, and the settings.
struct Fleet<'a> {
    members: &'a [Member],
    problems: Vec<Problem>,
    alone: Vec<Plan>,
    alone_motions: Vec<Vec<[f64; 3]>>,
    separation: f64,
    speed: f64,
    settings: &'a Settings,
    started: Instant,
}

/// One attempt's plans and motions (`None` for robots it did not reach), the robots it
/// planned in their order, and the robot that failed it, with whether it failed alone.
struct Attempt {
    plans: Vec<Option<Plan>>,
    motions: Vec<Option<Vec<[f64; 3]>>>,
    planned: Vec<usize>,
    failed: Option<(usize, bool)>,
}

impl Attempt {
    /// Whether robot `i` has a plan in this attempt and it is optimal.
    fn optimal(&self, i: usize) -> bool {
        self.plans[i]
            .as_ref()
            .is_some_and(|p| p.status == Status::Optimal)
    }

    /// The first robot in `order` whose plan is kept but feasible only.
    fn first_unproven(&self, order: &[usize]) -> Option<usize> {
        order
            .iter()
            .copied()
            .find(|&i| self.planned.contains(&i) && !self.optimal(i))
    }

    /// How good an answer this attempt is: robots planned, then optimal plans among them.
    fn rank(&self) -> (usize, usize) {
        let optimal = self.planned.iter().filter(|&&i| self.optimal(i)).count();
        (self.planned.len(), optimal)
    }
}

/// Plans the robots in `order`, reusing from `made` the plans whose robots planned among keep
/// their plans, until one fails or the deadline passes.
fn attempt(
    f: &Fleet,
    order: &[usize],
    made: &mut [Option<Made>],
    version: &mut u64,
    lenient: bool,
    progress: &mut impl FnMut(Progress<'_>),
) -> Result<Attempt, ProblemError> {
    let n = f.members.len();
    let mut plans: Vec<Option<Plan>> = vec![None; n];
    let mut motions: Vec<Option<Vec<[f64; 3]>>> = vec![None; n];
    let mut paths: Vec<Option<MovingObstacle>> = vec![None; n];
    let mut versions: Vec<Option<u64>> = vec![None; n];
    let mut planned: Vec<usize> = Vec::new();
    for &i in order {
        if f.settings.limit_from(f.started).is_zero() || f.settings.cancelled() {
            break;
        }
        let reusable = made[i].as_ref().filter(|m| {
            m.against.iter().all(|&(j, v)| versions[j] == Some(v))
                && planned.iter().all(|&j| {
                    motions[j]
                        .as_deref()
                        .is_none_or(|o| closest(&m.motion, o).1 >= f.separation)
                })
        });
        let (problem, plan) = if let Some(m) = reusable {
            let full = Problem::new(among(&f.members[i].spec, &paths, &planned))?;
            versions[i] = Some(m.version);
            let plan = settle(&full, &m.plan, f.settings);
            (full, plan)
        } else if plan::converged(&f.problems[i], f.alone[i].status) {
            let (full, plan, near) = plan_among(
                &f.members[i],
                (&f.alone[i], &f.alone_motions[i]),
                &motions,
                &paths,
                &planned,
                (f.separation, f.speed),
                (f.settings, lenient),
            )?;
            *version += 1;
            versions[i] = Some(*version);
            made[i] = Some(Made {
                plan: plan.clone(),
                motion: Vec::new(),
                against: near
                    .iter()
                    .map(|&j| (j, versions[j].unwrap_or(0)))
                    .collect(),
                version: *version,
            });
            (full, plan)
        } else {
            (f.problems[i].clone(), f.alone[i].clone())
        };
        let m = motion(&problem, &plan);
        if let Some(made) = made[i].as_mut().filter(|m| m.motion.is_empty()) {
            made.motion.clone_from(&m);
        }
        let good = plan::converged(&problem, plan.status)
            || (plan.status == Status::Feasible && problem.has_objective());
        if good {
            let (path, stray) = path_of(&m);
            paths[i] = Some(MovingObstacle {
                radius: f.separation - problem.spec().clearance + stray + SEPARATION_SLACK,
                path,
            });
            planned.push(i);
            progress(Progress::Planned(i, &plan));
        }
        plans[i] = Some(plan);
        motions[i] = Some(m);
        if !good {
            let alone = !plan::converged(&f.problems[i], f.alone[i].status);
            return Ok(Attempt {
                plans,
                motions,
                planned,
                failed: Some((i, alone)),
            });
        }
    }
    Ok(Attempt {
        plans,
        motions,
        planned,
        failed: None,
    })
}

/// The fleet's status, least separation and conflict after the attempt answered. The conflict is
/// the closest pair when it is too close, or, for a robot that found no plan among the others,
/// the robot its best attempt comes closest to.
fn conclude(a: &Attempt, separation: f64) -> (FleetStatus, Option<f64>, Option<Conflict>) {
    let closest = closest_pair(&a.motions);
    let min_separation = closest.map(|c| c.distance);
    let mut conflict = closest.filter(|c| c.distance < separation);
    if let Some((i, false)) = a.failed {
        conflict = conflict.or_else(|| nearest_to(&a.motions, i));
    }
    let plans = &a.plans;
    let status = match a.failed {
        Some((i, _))
            if plans[i]
                .as_ref()
                .is_some_and(|p| p.status == Status::TimeLimit) =>
        {
            FleetStatus::TimeLimit
        }
        Some((_, true)) => FleetStatus::Failed,
        Some(_) => FleetStatus::Conflict,
        None if plans.iter().any(Option::is_none) => FleetStatus::TimeLimit,
        None if conflict.is_some() => FleetStatus::Conflict,
        None if plans.iter().flatten().all(|p| p.status == Status::Optimal) => FleetStatus::Optimal,
        None => FleetStatus::Feasible,
    };
    (status, min_separation, conflict)
}

/// Plans the fleet `members` so that no two robots' centres come closer than `separation` (see
/// the module header), within `settings`' deadline; `progress` hears of each plan as it is made.
pub fn plan_fleet(
    members: &[Member],
    separation: f64,
    settings: &Settings,
    strategy: &Strategy,
    mut progress: impl FnMut(Progress<'_>),
) -> Result<FleetPlan, ProblemError> {
    let started = Instant::now();
    let problems: Vec<Problem> = members
        .iter()
        .map(|m| Problem::new(m.spec.clone()))
        .collect::<Result<_, _>>()?;
    // Every robot alone, in parallel: the plan of a robot that meets no other, and the warm
    // start of one that does.
    let alone: Vec<Plan> = problems
        .par_iter()
        .map(|p| {
            search::solve(p, settings, strategy)
                .unwrap_or_else(|_| plan::of_default_guess(p, Status::NumericalError))
        })
        .collect();
    let alone_motions: Vec<Vec<[f64; 3]>> = problems
        .iter()
        .zip(&alone)
        .map(|(p, a)| motion(p, a))
        .collect();
    let mut order = order(members, &alone_motions, separation);
    let speed = way_speed(&alone_motions);
    let fleet = Fleet {
        members,
        problems,
        alone,
        alone_motions,
        separation,
        speed,
        settings,
        started,
    };
    // Each robot's last plan, the robots it was planned among (with their plans' versions) and
    // its own version: a later order reuses it while those robots keep those plans.
    let mut made: Vec<Option<Made>> = vec![None; members.len()];
    let mut version = 0u64;
    let mut attempts = 0;
    // The best attempt so far by [`Attempt::rank`], with its order.
    let mut furthest: Option<(Attempt, Vec<usize>)> = None;
    let mut lenient = false;
    // The first attempt that planned every robot.
    let mut complete: Option<usize> = None;
    let (a, order, earlier) = loop {
        attempts += 1;
        let a = attempt(
            &fleet,
            &order,
            &mut made,
            &mut version,
            lenient,
            &mut progress,
        )?;
        // The robot to plan first next: the one that failed, or the first whose plan is
        // feasible only; none when every robot has an optimal plan, or the deadline passed.
        let next = a.failed.map(|f| f.0).or_else(|| a.first_unproven(&order));
        let whole = a.planned.len() == members.len();
        if next.is_none() && whole {
            break (a, order, false);
        }
        if whole {
            complete.get_or_insert(attempts);
        }
        let time_left = !settings.limit_from(started).is_zero() && !settings.cancelled();
        let more = attempts < MAX_ORDERS && complete.is_none_or(|c| attempts < c + PROVING_ORDERS);
        let retry = !lenient && more && time_left && next.is_some_and(|i| order[0] != i);
        let (best, earlier) = match furthest.take() {
            Some(f) if f.0.rank() > a.rank() => (f, true),
            _ => ((a, order.clone()), false),
        };
        // When no order planned every robot, a last one keeps a feasible plan along a way.
        let last = !retry && !lenient && time_left && best.0.failed.is_some_and(|f| !f.1);
        if !retry && !last {
            break (best.0, best.1, earlier);
        }
        lenient = last;
        furthest = Some(best);
        if let Some(i) = next {
            order.retain(|&j| j != i);
            order.insert(0, i);
        }
        progress(Progress::Restart(&order));
    };
    if earlier {
        // The answer is an earlier attempt's: its plans are sent again after a restart.
        progress(Progress::Restart(&order));
        for &i in &a.planned {
            if let Some(p) = &a.plans[i] {
                progress(Progress::Planned(i, p));
            }
        }
    }
    let (status, min_separation, conflict) = conclude(&a, separation);
    Ok(FleetPlan {
        status,
        plans: a.plans,
        order,
        attempts,
        min_separation,
        conflict,
    })
}
