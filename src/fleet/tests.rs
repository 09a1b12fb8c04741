//! The order loop's answer when an attempt is cut short.
use super::*;
use crate::problem::Pose;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Sixteen preset robots on a 4 × 4 grid 3 m apart, robot i sent to cell `perm[i]`.
fn grid(perm: &[usize; 16]) -> Vec<Member> {
    let cell = |i: usize| Pose {
        x: 3.0 * (i % 4) as f64,
        y: 3.0 * (i / 4) as f64,
        heading: 0.0,
    };
    perm.iter()
        .enumerate()
        .map(|(i, &j)| Member {
            spec: ProblemSpec {
                start: cell(i),
                goal: cell(j),
                ..Default::default()
            },
            priority: 0,
        })
        .collect()
}

#[test]
fn an_order_cut_short_is_not_answered_over_one_that_planned_every_robot() {
    // The first order plans every robot, one only feasibly; the next is cancelled at its start.
    let members = grid(&[1, 7, 14, 11, 12, 3, 9, 0, 6, 2, 5, 13, 8, 10, 4, 15]);
    let stop = Arc::new(AtomicBool::new(false));
    let settings = Settings {
        cancel: vec![stop.clone()],
        ..Settings::default()
    };
    let (mut planned, mut whole_at) = (0, None);
    let mut restarts = 0;
    let fleet = plan_fleet(
        &members,
        2.0,
        &settings,
        &Strategy::default(),
        |p| match p {
            Progress::Planned(..) => planned += 1,
            Progress::Restart(_) => {
                restarts += 1;
                if planned == members.len() && whole_at.is_none() {
                    whole_at = Some(restarts);
                    stop.store(true, Ordering::Relaxed);
                }
                planned = 0;
            }
        },
    )
    .unwrap();
    let whole_at = whole_at.expect("an order planned every robot, then another began");
    assert_eq!(fleet.attempts, whole_at + 1);
    assert!(fleet.plans.iter().all(Option::is_some));
    assert_eq!(fleet.status, FleetStatus::Feasible);
    assert!(fleet.min_separation.unwrap() >= 2.0);
}
