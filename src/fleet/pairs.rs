//! The pairwise check of a fleet's motions, each sampled every [`CHECK_PERIOD`] on a common
//! clock and held at its ends: where two robots come closest.
use super::{CHECK_PERIOD, Conflict};

/// Where robot positions `a` and `b` (each sampled every [`CHECK_PERIOD`] on a common clock,
/// held at their ends) come closest: (t, distance).
pub(super) fn closest(a: &[[f64; 3]], b: &[[f64; 3]]) -> (f64, f64) {
    let (Some(fa), Some(fb)) = (a.first(), b.first()) else {
        return (0.0, f64::INFINITY);
    };
    let t0 = fa[0].min(fb[0]);
    let end = a
        .last()
        .map_or(t0, |s| s[0])
        .max(b.last().map_or(t0, |s| s[0]));
    // Each motion's first sample later than t, advanced as t grows.
    let at = |m: &[[f64; 3]], i: &mut usize, t: f64| {
        while *i < m.len() && m[*i][0] <= t {
            *i += 1;
        }
        let i = *i;
        if i == 0 {
            return (m[0][1], m[0][2]);
        }
        if i == m.len() {
            return (m[i - 1][1], m[i - 1][2]);
        }
        let (p, q) = (m[i - 1], m[i]);
        let f = (t - p[0]) / (q[0] - p[0]);
        (p[1] + f * (q[1] - p[1]), p[2] + f * (q[2] - p[2]))
    };
    let steps = ((end - t0) / CHECK_PERIOD).ceil().max(0.0) as usize;
    let mut best = (t0, f64::INFINITY);
    let (mut ia, mut ib) = (0, 0);
    for k in 0..=steps {
        let t = (t0 + k as f64 * CHECK_PERIOD).min(end);
        let (pa, pb) = (at(a, &mut ia, t), at(b, &mut ib, t));
        // Squared distances compared, the root taken of the least.
        let (dx, dy) = (pa.0 - pb.0, pa.1 - pb.1);
        let d2 = dx * dx + dy * dy;
        if d2 < best.1 {
            best = (t, d2);
        }
    }
    (best.0, best.1.sqrt())
}

/// The robot whose motion comes closest to robot `i`'s, as a pair.
pub(super) fn nearest_to(motions: &[Option<Vec<[f64; 3]>>], i: usize) -> Option<Conflict> {
    let mine = motions[i].as_deref()?;
    motions
        .iter()
        .enumerate()
        .filter(|&(j, _)| j != i)
        .filter_map(|(j, m)| m.as_deref().map(|m| (j, closest(mine, m))))
        .min_by(|a, b| a.1.1.total_cmp(&b.1.1))
        .map(|(j, (t, distance))| Conflict {
            a: i.min(j),
            b: i.max(j),
            t,
            distance,
        })
}

/// The closest pair of robots among `motions` (`None` for robots without one).
pub(super) fn closest_pair(motions: &[Option<Vec<[f64; 3]>>]) -> Option<Conflict> {
    let mut best: Option<Conflict> = None;
    for a in 0..motions.len() {
        for b in a + 1..motions.len() {
            let (Some(ma), Some(mb)) = (&motions[a], &motions[b]) else {
                continue;
            };
            let (t, distance) = closest(ma, mb);
            if best.is_none_or(|c| distance < c.distance) {
                best = Some(Conflict { a, b, t, distance });
            }
        }
    }
    best
}
