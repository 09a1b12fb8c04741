//! Workspaces of finished solves, kept per thread for the next solve there (a multi-start's
//! starts and polishing legs, a sweep's points, a server's requests on its blocking threads): a
//! solve then allocates nothing and touches no fresh memory. A reused workspace is reset to
//! exactly what a new one holds, so results do not depend on it.
use super::super::Settings;
use super::super::ocp::Ocp;
use super::Solver;
use super::workspace::Workspace;

/// Workspaces of finished solves, kept per thread for the next solve there (a multi-start's
/// starts and polishing legs, a sweep's points, a server's requests on its blocking threads): a
/// solve then allocates nothing, and touches no fresh memory. A reused workspace is reset to
/// exactly what a new one holds, so results do not depend on it.
const POOL_SIZE: usize = 4;

/// The most memory a thread's pool keeps (by [`Workspace::footprint`]): a workspace of the most
/// constraint rows the limits accept (two obstacles at N = 2000, about 22 MB) is kept, since
/// faulting in a fresh one takes more than a short time limit leaves for the setup (13 ms).
pub(super) const POOL_MAX_BYTES: usize = 24 << 20;

thread_local! {
    pub(super) static POOL: std::cell::RefCell<Vec<Workspace>> = const { std::cell::RefCell::new(Vec::new()) };
}

#[cfg(test)]
thread_local! {
    pub(super) static NO_POOL: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// The largest workspace from this thread's pool (or a new, empty one): its buffers hold any
/// smaller problem without reallocating.
pub(super) fn pooled() -> Workspace {
    #[cfg(test)]
    if NO_POOL.with(|p| p.get()) {
        return Workspace::default();
    }
    POOL.with(|p| {
        let mut p = p.borrow_mut();
        let largest = (0..p.len()).max_by_key(|&i| p[i].footprint())?;
        Some(p.swap_remove(largest))
    })
    .unwrap_or_default()
}

/// Leaves a workspace sized for `problem` in this thread's pool (when it fits
/// [`POOL_MAX_BYTES`]), its memory touched, so that the thread's next solves up to that size
/// fault in no fresh pages.
pub fn prewarm<P: Ocp>(problem: &P) {
    drop(Solver::new(problem, Settings::default()));
}

/// Bytes kept in this thread's pool.
pub fn pooled_bytes() -> usize {
    POOL.with(|p| kept_bytes(&p.borrow()))
}

fn kept_bytes(pool: &[Workspace]) -> usize {
    pool.iter().map(Workspace::footprint).sum()
}

impl<P: Ocp> Drop for Solver<'_, P> {
    fn drop(&mut self) {
        let ws = std::mem::take(&mut self.ws);
        // During thread teardown the pool may be gone already: the workspace is then freed.
        let _ = POOL.try_with(|p| {
            let mut p = p.borrow_mut();
            if p.len() < POOL_SIZE && kept_bytes(&p) + ws.footprint() <= POOL_MAX_BYTES {
                p.push(ws);
            }
        });
    }
}
