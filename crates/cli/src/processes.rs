//! The processes of one run: this one alone, or the MPI ranks of an `mpirun` launch (with the
//! cargo feature `mpi`). Every process holds the whole model and takes the same steps; the MD pair
//! work is split between them by stripes of atoms (`nanoindent_md::decompose`), and only rank 0
//! writes the run's folder.

use anyhow::Result;
use nanoindent_core::comm::{Comm, Serial};
use std::sync::{Arc, OnceLock};

static COMM: OnceLock<Arc<dyn Comm>> = OnceLock::new();

/// The processes of this run (one, until [`start`] found an MPI launch).
pub fn comm() -> Arc<dyn Comm> {
    COMM.get().cloned().unwrap_or_else(|| Arc::new(Serial))
}

/// True on the process that writes the output (rank 0).
pub fn writes_output() -> bool {
    comm().rank() == 0
}

/// Number of processes this launcher started on this machine (1 without `mpirun`), from the
/// environment that Open MPI, MPICH and PMIx launchers set.
fn launched_here() -> usize {
    ["OMPI_COMM_WORLD_LOCAL_SIZE", "MPI_LOCALNRANKS", "OMPI_COMM_WORLD_SIZE", "PMI_SIZE"]
        .iter()
        .find_map(|k| std::env::var(k).ok()?.parse().ok())
        .unwrap_or(1)
}

/// Default worker threads per process: the cores shared among the processes on this machine.
pub fn default_threads() -> usize {
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    (cores / launched_here().max(1)).max(1)
}

/// Joins the run's MPI processes when `mpirun` started this one; a guard that ends MPI when
/// dropped. Without the `mpi` feature, a launch of several processes is refused (each would run
/// the whole scenario into the same folder).
pub fn start() -> Result<Option<MpiGuard>> {
    if launched_in_all() <= 1 {
        return Ok(None);
    }
    start_mpi()
}

/// Number of processes the launcher started in all (1 without `mpirun`).
fn launched_in_all() -> usize {
    ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE"].iter().find_map(|k| std::env::var(k).ok()?.parse().ok()).unwrap_or(1)
}

#[cfg(not(feature = "mpi"))]
/// Stand-in for the MPI environment in a build without MPI.
pub struct MpiGuard;

#[cfg(not(feature = "mpi"))]
fn start_mpi() -> Result<Option<MpiGuard>> {
    anyhow::bail!(
        "started as one of {} MPI processes, but this build has no MPI: build with `cargo build --release --features mpi`",
        launched_in_all()
    )
}

#[cfg(feature = "mpi")]
pub use with_mpi::MpiGuard;

#[cfg(feature = "mpi")]
fn start_mpi() -> Result<Option<MpiGuard>> {
    with_mpi::start()
}

/// Ends the job of all processes after an error on one (the others would wait for it forever).
pub fn abort_others(code: i32) {
    #[cfg(feature = "mpi")]
    with_mpi::abort(code);
    #[cfg(not(feature = "mpi"))]
    let _ = code;
}

#[cfg(feature = "mpi")]
mod with_mpi {
    use super::COMM;
    use anyhow::{Result, anyhow};
    use mpi::Threading;
    use mpi::datatype::PartitionMut;
    use mpi::topology::SimpleCommunicator;
    use mpi::traits::*;
    use nanoindent_core::comm::Comm;
    use std::sync::Arc;

    /// The MPI environment; ends MPI when dropped.
    pub struct MpiGuard {
        _universe: mpi::environment::Universe,
    }

    /// `MPI_COMM_WORLD`.
    struct World {
        world: SimpleCommunicator,
        rank: usize,
        size: usize,
        /// Counts and displacements of the last gather, in MPI's integers (kept: no
        /// allocation per call).
        partition: std::sync::Mutex<(Vec<i32>, Vec<i32>)>,
    }

    // SAFETY: MPI runs at MPI_THREAD_SERIALIZED (checked in `start`) and the time loop makes its
    // calls from one thread at a time (the thread that runs the command; parallel loops never
    // communicate).
    unsafe impl Send for World {}
    unsafe impl Sync for World {}

    impl std::fmt::Debug for World {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            write!(f, "MPI rank {} of {}", self.rank, self.size)
        }
    }

    impl Comm for World {
        fn rank(&self) -> usize {
            self.rank
        }
        fn size(&self) -> usize {
            self.size
        }
        fn all_gather(&self, local: &[f64], counts: &[usize], out: &mut [f64]) {
            let mut p = self.partition.lock().expect("gather partition");
            let (c, d) = &mut *p;
            c.clear();
            c.extend(counts.iter().map(|&n| n as i32));
            d.clear();
            d.extend(counts.iter().scan(0i32, |at, &n| Some(std::mem::replace(at, *at + n as i32))));
            let mut part = PartitionMut::new(out, &c[..], &d[..]);
            self.world.all_gather_varcount_into(local, &mut part);
        }
        fn any(&self, flag: bool) -> bool {
            let mut out = 0u8;
            self.world.all_reduce_into(&u8::from(flag), &mut out, mpi::collective::SystemOperation::max());
            out != 0
        }
    }

    pub fn start() -> Result<Option<MpiGuard>> {
        let (universe, level) = mpi::initialize_with_threading(Threading::Serialized)
            .ok_or_else(|| anyhow!("MPI could not be started (or was started twice)"))?;
        if level < Threading::Serialized {
            return Err(anyhow!("this MPI library offers only {level:?} threading; nanoindent needs Serialized"));
        }
        let world = universe.world();
        let (rank, size) = (world.rank() as usize, world.size() as usize);
        let partition = std::sync::Mutex::new((Vec::new(), Vec::new()));
        let _ = COMM.set(Arc::new(World { world, rank, size, partition }));
        Ok(Some(MpiGuard { _universe: universe }))
    }

    pub fn abort(code: i32) {
        if let Some(c) = COMM.get()
            && c.size() > 1
        {
            mpi::topology::SimpleCommunicator::world().abort(code);
        }
    }
}
