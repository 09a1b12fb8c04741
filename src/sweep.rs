//! Sweeps: one solve per (scenario, energy weight, time weight), in parallel across the cores.
//! Their plans do not depend on the order in which the points finish.
//!
//! Each scenario's grid is solved in two phases. First every point runs the multi-start
//! ([`crate::search`]; unless the request says, [`SWEEP_DEFAULT_STARTS`] starts, or a single
//! solve's [`crate::search::DEFAULT_STARTS`] for pure-time and pure-energy points, and no
//! polishing but at pure-time points). Then
//! continuation: in rounds, every point is re-solved from each grid neighbour's current plan
//! (left, right, up, down in the weight grid) and keeps the best of its
//! own plan and those, by [`crate::search::compare`]. A round reads only the previous round's
//! plans, so the result does not depend on scheduling; rounds stop when nothing improves (at most
//! [`CONTINUATION_ROUNDS`]). At the end every point is at least as good as each neighbour's plan
//! re-optimised from there, which keeps the trade-off curves free of jumps between local optima.
//! [`Continuation::Forward`] instead makes one pass in waves of equal α index + β index, each
//! point re-solved from its neighbours one index lower, so that each wave is final, and can be
//! answered, as soon as it is solved.
use crate::plan::{self, Origin, Plan};
use crate::problem::Problem;
use crate::search::{self, Strategy, compare, solve_one, warm_from};
use crate::solver::Settings;
use rayon::prelude::*;
use std::cmp::Ordering;
use std::sync::atomic::{AtomicUsize, Ordering as AtomicOrdering};
use std::sync::{Arc, OnceLock};
use std::time::Instant;

/// Most continuation rounds per scenario.
pub const CONTINUATION_ROUNDS: usize = 4;

/// Initial barrier parameter of a continuation re-solve from a neighbour's plan: larger than a
/// single solve's polishing legs use, since a grid neighbour's optimum lies further off.
pub const CONTINUATION_MU_INIT: f64 = 3e-3;

/// Starts per point when the request does not say: fewer than a single solve's
/// [`search::DEFAULT_STARTS`], since continuation from the neighbours' plans supplies most of the
/// diversity further starts would.
pub const SWEEP_DEFAULT_STARTS: usize = 2;

/// Polishing rounds of each point's multi-start but the pure-time ones: none, since
/// continuation re-solves every point through its grid neighbours, which is what polishing does.
pub const SWEEP_POLISH_ROUNDS: usize = 0;

/// Starts of the points that were given none: a pure-time or pure-energy point has a single
/// solve's [`search::DEFAULT_STARTS`], so that it ends at or below a standalone solve (its row is
/// reached from the mixed-weight points only by long re-solves); the others [`SWEEP_DEFAULT_STARTS`].
fn default_starts(problem: &Problem) -> usize {
    if problem.has_objective() && !problem.weighs_time_and_energy() {
        search::DEFAULT_STARTS
    } else {
        SWEEP_DEFAULT_STARTS
    }
}

/// One point to solve.
#[derive(Debug, Clone)]
pub struct SweepTask {
    /// Scenario index.
    pub scenario: usize,
    /// Index of α in the energy-weight grid.
    pub energy_index: usize,
    /// Index of β in the time-weight grid.
    pub time_index: usize,
    /// α.
    pub energy_weight: f64,
    /// β.
    pub time_weight: f64,
    /// The validated problem.
    pub problem: Problem,
}

/// How a sweep continues its points from their grid neighbours' plans.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Continuation {
    /// Rounds in which every point is re-solved from each of its four neighbours' plans, until
    /// nothing improves: a scenario's points are known together, at its end.
    #[default]
    Rounds,
    /// One pass in waves of equal α index + β index: each point is re-solved once from the final
    /// plans of its neighbours one index lower, and is known as soon as its wave is.
    Forward,
}

/// Solves every task; `on_point(index, task, plan)` is called on the calling thread as plans are
/// known, and may return `false` to stop the remaining points: with [`Continuation::Rounds`] in
/// task order, a scenario at a time; with [`Continuation::Forward`] a wave at a time, each in
/// task order. `plan` is `None` for a point the sweep's deadline left unsolved: past it, every
/// point not yet reached is answered so at once, at no cost. After a cancellation nothing more
/// is answered. `starts` is the multi-start count of each point (0 = [`SWEEP_DEFAULT_STARTS`],
/// or [`search::DEFAULT_STARTS`] for pure-time and pure-energy points).
pub fn run<F>(
    tasks: &[SweepTask],
    settings: &Settings,
    starts: usize,
    continuation: Continuation,
    mut on_point: F,
) where
    F: FnMut(usize, &SweepTask, Option<Plan>) -> bool,
{
    let expired = || settings.deadline.is_some_and(|d| Instant::now() >= d);
    let halted = || settings.cancelled() || expired();
    let mut begin = 0;
    while begin < tasks.len() {
        let scenario = tasks[begin].scenario;
        let end = tasks[begin..]
            .iter()
            .position(|t| t.scenario != scenario)
            .map_or(tasks.len(), |p| begin + p);
        let group = &tasks[begin..end];
        let mut emit =
            |i: usize, p: Option<Plan>| !settings.cancelled() && on_point(begin + i, &group[i], p);
        let go_on = match continuation {
            Continuation::Rounds => solve_group(group, settings, starts, &halted)
                .into_iter()
                .enumerate()
                .all(|(i, p)| emit(i, p)),
            Continuation::Forward => solve_forward(group, settings, starts, &halted, &mut emit),
        };
        if !go_on {
            return;
        }
        begin = end;
    }
}

/// [`run`] with every point's plan kept, in task order (`None` where the deadline left a point
/// unsolved or a cancellation unanswered).
pub fn collect(
    tasks: &[SweepTask],
    settings: &Settings,
    starts: usize,
    continuation: Continuation,
) -> Vec<Option<Plan>> {
    let mut plans = vec![None; tasks.len()];
    run(tasks, settings, starts, continuation, |i, _, p| {
        plans[i] = p;
        true
    });
    plans
}

/// The points of one scenario whose problems are the same NLP: weights (α, β)/max(α, β) equal.
/// `class[i]` is the index of the first point of i's class (its representative).
fn classes(group: &[SweepTask]) -> Vec<usize> {
    let key = |t: &SweepTask| {
        let w = t.problem.solver_weights();
        (w.0.to_bits(), w.1.to_bits())
    };
    (0..group.len())
        .map(|i| {
            (0..i)
                .find(|&j| key(&group[j]) == key(&group[i]))
                .unwrap_or(i)
        })
        .collect()
}

/// Multi-start on each class representative, continuation rounds between grid neighbours, and
/// every point's plan from its class's (re-evaluated with its own weights).
///
/// Round t of a representative reads only round t − 1's plans of itself and its neighbour
/// classes (round 0 is its multi-start), so it can begin as soon as those are known, while other
/// representatives are still in round t − 1: the rounds run as a dependency graph on rayon's
/// pool rather than one after another with a barrier between them. Which thread runs what, and
/// when, changes nothing in the result. A round after one in which nothing improved has nothing
/// to re-solve, as the rounds' stop rule wants.
fn solve_group(
    group: &[SweepTask],
    settings: &Settings,
    starts: usize,
    halted: &(dyn Fn() -> bool + Sync),
) -> Vec<Option<Plan>> {
    let class = classes(group);
    let reps: Vec<usize> = (0..group.len()).filter(|&i| class[i] == i).collect();
    // Neighbour classes of each representative: the classes of the grid neighbours of any of
    // its members.
    let neighbours: Vec<Vec<usize>> = (0..group.len())
        .map(|r| {
            let mut out: Vec<usize> = Vec::new();
            if class[r] != r {
                return out;
            }
            let members = group.iter().enumerate().filter(|&(m, _)| class[m] == r);
            for tm in members.map(|(_, t)| t) {
                for (j, tj) in group.iter().enumerate() {
                    let d = tj.energy_index.abs_diff(tm.energy_index)
                        + tj.time_index.abs_diff(tm.time_index);
                    if d == 1 && class[j] != r && !out.contains(&class[j]) {
                        out.push(class[j]);
                    }
                }
            }
            out.sort_unstable();
            out
        })
        .collect();
    let graph = Rounds::new(group, &reps, neighbours, settings, starts, halted);
    rayon::scope(|s| {
        for &r in &reps {
            let graph = &graph;
            s.spawn(move |s| graph.run(s, r, 0));
        }
    });
    let last = graph.into_last();
    (0..group.len())
        .map(|i| {
            let rep = last[class[i]].as_ref()?;
            if class[i] == i {
                return Some(rep.clone());
            }
            // Same NLP: the same controls, with this point's weights.
            Some(plan::reweighted(&group[i].problem, rep))
        })
        .collect()
}

/// A representative's plan after a round, and whether that round improved it. Shared: a round
/// that does not improve a plan passes the same one on, so each representative holds one copy
/// per improvement, whatever the rounds left after a deadline.
type RoundResult = (Option<Arc<Plan>>, bool);

/// The continuation rounds of one scenario's grid as a dependency graph: task (r, t) is round t
/// of representative r (t = 0: its multi-start), run once round t − 1 of r and of each of its
/// neighbour classes has finished.
struct Rounds<'a> {
    group: &'a [SweepTask],
    /// Neighbour classes of each representative (empty for the other points).
    neighbours: Vec<Vec<usize>>,
    /// The representatives whose round t + 1 reads round t of r: r and the classes that have r
    /// as a neighbour.
    dependents: Vec<Vec<usize>>,
    /// `results[t][r]`: r's plan after round t, set once.
    results: Vec<Vec<OnceLock<RoundResult>>>,
    /// `pending[t][r]`: round t − 1 results that task (r, t) still waits for.
    pending: Vec<Vec<AtomicUsize>>,
    settings: &'a Settings,
    starts: usize,
    halted: &'a (dyn Fn() -> bool + Sync),
}

impl<'a> Rounds<'a> {
    fn new(
        group: &'a [SweepTask],
        reps: &[usize],
        neighbours: Vec<Vec<usize>>,
        settings: &'a Settings,
        starts: usize,
        halted: &'a (dyn Fn() -> bool + Sync),
    ) -> Self {
        let n = group.len();
        let mut dependents: Vec<Vec<usize>> = vec![Vec::new(); n];
        for &r in reps {
            dependents[r].push(r);
            for &j in &neighbours[r] {
                dependents[j].push(r);
            }
        }
        let results = (0..=CONTINUATION_ROUNDS)
            .map(|_| (0..n).map(|_| OnceLock::new()).collect())
            .collect();
        let pending = (0..=CONTINUATION_ROUNDS)
            .map(|_| {
                (0..n)
                    .map(|r| AtomicUsize::new(1 + neighbours[r].len()))
                    .collect()
            })
            .collect();
        Self {
            group,
            neighbours,
            dependents,
            results,
            pending,
            settings,
            starts,
            halted,
        }
    }

    /// Runs task (r, t), then spawns each task of round t + 1 that no longer waits for anything.
    fn run<'s>(&'s self, scope: &rayon::Scope<'s>, r: usize, t: usize) {
        let result = if t == 0 {
            (self.multistart(r).map(Arc::new), true)
        } else {
            self.round(r, t)
        };
        // Set once: each task runs once, spawned by the last of its inputs to finish.
        let _ = self.results[t][r].set(result);
        if t == CONTINUATION_ROUNDS {
            return;
        }
        for &d in &self.dependents[r] {
            if self.pending[t + 1][d].fetch_sub(1, AtomicOrdering::AcqRel) == 1 {
                scope.spawn(move |s| self.run(s, d, t + 1));
            }
        }
    }

    fn multistart(&self, r: usize) -> Option<Plan> {
        multistart(
            &self.group[r].problem,
            self.settings,
            self.starts,
            self.halted,
        )
    }

    /// Round t ≥ 1 of representative r: its plan re-solved from each neighbour class whose plan
    /// changed in round t − 1, the best kept if better than its own.
    fn round(&self, r: usize, t: usize) -> RoundResult {
        let before = |j: usize| self.results[t - 1][j].get();
        let own = before(r).and_then(|(p, _)| p.as_ref());
        if (self.halted)() {
            return (own.cloned(), false);
        }
        let sources: Vec<(usize, &Plan)> = self.neighbours[r]
            .iter()
            .filter_map(|&j| match before(j) {
                Some((Some(p), true)) => Some((j, &**p)),
                _ => None,
            })
            .collect();
        match own.and_then(|own| improve(r, self.group, own, &sources, self.settings, self.halted))
        {
            Some(better) => (Some(Arc::new(better)), true),
            None => (own.cloned(), false),
        }
    }

    /// Every point's plan after the last round (`None` where a multi-start gave none).
    fn into_last(self) -> Vec<Option<Plan>> {
        let mut results = self.results;
        let last = results.pop().unwrap_or_default();
        // The earlier rounds' shares go first, so that most plans are moved out, not copied.
        drop(results);
        last.into_iter()
            .map(|cell| {
                let plan = cell.into_inner().and_then(|(p, _)| p)?;
                Some(Arc::try_unwrap(plan).unwrap_or_else(|shared| (*shared).clone()))
            })
            .collect()
    }
}

/// The multi-start of a point (unless the request says, [`default_starts`], and no polishing);
/// `None` once the sweep is halted.
fn multistart(
    problem: &Problem,
    settings: &Settings,
    starts: usize,
    halted: &(dyn Fn() -> bool + Sync),
) -> Option<Plan> {
    if halted() {
        return None;
    }
    let starts = if starts == 0 {
        default_starts(problem)
    } else {
        starts
    };
    // A pure-time point is polished as a standalone solve is: continuation reaches it from its
    // mixed-weight neighbours only by long re-solves.
    let polish_rounds = if problem.weighs_time_only() {
        None
    } else {
        Some(SWEEP_POLISH_ROUNDS)
    };
    let strategy = Strategy {
        polish_rounds,
        ..Strategy::starts(starts)
    };
    search::solve(problem, settings, &strategy).ok()
}

/// [`Continuation::Forward`] over one scenario's grid: waves of equal α index + β index, each
/// solved in parallel and handed to `emit` in task order as soon as it is done. A point of a wave
/// starts from the plan of an earlier point with the same NLP (weights equal up to scale), or
/// else from its multi-start, and is then re-solved from the plans of its neighbours one index
/// lower, the best kept. Returns `false` when `emit` stopped it.
fn solve_forward(
    group: &[SweepTask],
    settings: &Settings,
    starts: usize,
    halted: &(dyn Fn() -> bool + Sync),
    emit: &mut dyn FnMut(usize, Option<Plan>) -> bool,
) -> bool {
    let wave = |t: &SweepTask| t.energy_index + t.time_index;
    let key = |t: &SweepTask| {
        let w = t.problem.solver_weights();
        (w.0.to_bits(), w.1.to_bits())
    };
    let mut known: Vec<Option<Plan>> = vec![None; group.len()];
    for d in 0..=group.iter().map(wave).max().unwrap_or(0) {
        let members: Vec<usize> = (0..group.len()).filter(|&i| wave(&group[i]) == d).collect();
        let solved: Vec<Option<Plan>> = members
            .par_iter()
            .map(|&i| {
                let task = &group[i];
                let same = (0..group.len())
                    .find(|&j| wave(&group[j]) < d && key(&group[j]) == key(task))
                    .and_then(|j| known[j].as_ref());
                let own = match same {
                    Some(p) => plan::reweighted(&task.problem, p),
                    None => multistart(&task.problem, settings, starts, halted)?,
                };
                let sources: Vec<(usize, &Plan)> = (0..group.len())
                    .filter(|&j| {
                        let (a, b) = (&group[j], task);
                        (a.energy_index + 1 == b.energy_index && a.time_index == b.time_index)
                            || (a.energy_index == b.energy_index
                                && a.time_index + 1 == b.time_index)
                    })
                    .filter_map(|j| Some((j, known[j].as_ref()?)))
                    .collect();
                Some(improve(i, group, &own, &sources, settings, halted).unwrap_or(own))
            })
            .collect();
        for (&i, p) in members.iter().zip(solved) {
            known[i].clone_from(&p);
            if !emit(i, p) {
                return false;
            }
        }
    }
    true
}

/// The best plan for representative `r` from the neighbour classes whose plans changed in the
/// last round, if better than its own. The neighbours' re-solves run in parallel and are then
/// compared in neighbour order, so the result does not depend on which finishes first.
///
/// A point without an objective (α = β = 0) whose plan has converged is not re-solved: any
/// feasible plan is optimal there. Its plan is still offered to the neighbours, as a cold start
/// (μ and the bound multipliers of a fresh solve): without an objective its multipliers say
/// nothing about the neighbour's optimum.
fn improve(
    r: usize,
    group: &[SweepTask],
    own: &Plan,
    sources: &[(usize, &Plan)],
    settings: &Settings,
    halted: &(dyn Fn() -> bool + Sync),
) -> Option<Plan> {
    let task = &group[r];
    if !task.problem.has_objective() && plan::converged(&task.problem, own.status) {
        return None;
    }
    let tries: Vec<Option<Plan>> = sources
        .par_iter()
        .map(|&(j, from)| {
            if halted() {
                return None;
            }
            let mut guess = warm_from(&task.problem, from, CONTINUATION_MU_INIT);
            if !group[j].problem.has_objective() {
                // A plan without an objective is only feasible, not a neighbouring optimum:
                // its multipliers say nothing, so it starts like any initial guess (cold).
                guess.mu_init = None;
            }
            solve_one(&task.problem, settings.clone(), Some(&guess)).ok()
        })
        .collect();
    let mut best: Option<Plan> = None;
    for (&(j, _), p) in sources.iter().zip(tries) {
        let Some(mut p) = p else { continue };
        let bar = best.as_ref().unwrap_or(own);
        if compare(&p, bar) == Ordering::Less && improves(&p, bar) {
            p.solver.starts = own.solver.starts.clone();
            p.solver.starts.provenance =
                Origin::Continuation(group[j].energy_weight, group[j].time_weight).into();
            best = Some(p);
        }
    }
    // The fidelity of an improvement now, on this worker: the plans a group ends with need
    // nothing more, whenever its deadline passes.
    best.map(|p| plan::with_fidelity(&task.problem, p))
}

/// Whether `p` is better than `bar` by more than rounding: a strictly better status or, at equal
/// status, an objective lower by a relative 1e-9 (so rounds end).
fn improves(p: &Plan, bar: &Plan) -> bool {
    if p.status != bar.status {
        return true;
    }
    p.objective < bar.objective - 1e-9 * bar.objective.abs().max(1.0)
}
