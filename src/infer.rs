//! The inference backend of trained networks: libtorch (eager, as training runs them) or ONNX
//! Runtime on the network's ONNX graph (`net::onnx`), chosen once per process by
//! `clf --backend auto|torch|onnxruntime` (a global flag, like `--device`).
//!
//! At batch one on the CPU, ONNX Runtime runs the shipped networks 1.4–3× faster than libtorch
//! eager (docs/speed.md "Inference engines", `scripts/bench-inference`): it folds the batch
//! norms, picks blocked-layout convolution kernels and runs the graph without a dispatcher
//! per operator. `auto` (the default) uses it for networks on the CPU when its library loads,
//! and libtorch otherwise (on CUDA, or without ONNX Runtime). Training always runs on libtorch.
//!
//! The runtime is the shared library of the PyPI wheel `onnxruntime` that scripts/setup
//! installs beside libtorch, loaded at run time (never linked): `CLF_ONNXRUNTIME` names another
//! `libonnxruntime.so`, and build.rs records the wheel's path as the default.

use std::path::PathBuf;
use std::sync::{Mutex, OnceLock, RwLock};

use ort::session::Session;
use ort::value::TensorRef;

use crate::{Error, Result};

pub use clf_core::choices::BackendChoice;

static CHOICE: RwLock<BackendChoice> = RwLock::new(BackendChoice::Auto);

/// Sets the process's backend; `onnxruntime` is refused when its library does not load.
pub fn set(choice: BackendChoice) -> Result<()> {
    if choice == BackendChoice::OnnxRuntime {
        runtime().map_err(|message| Error::InvalidArgument {
            flag: "--backend".into(),
            field: "onnxruntime".into(),
            message,
        })?;
    }
    *CHOICE.write().unwrap_or_else(|e| e.into_inner()) = choice;
    Ok(())
}

/// The chosen backend ([`set`]; `Auto` until then).
pub fn choice() -> BackendChoice {
    *CHOICE.read().unwrap_or_else(|e| e.into_inner())
}

/// Whether networks on `device` run on ONNX Runtime.
pub fn use_onnxruntime(device: tch::Device) -> bool {
    match choice() {
        BackendChoice::Torch => false,
        BackendChoice::OnnxRuntime => true,
        BackendChoice::Auto => device == tch::Device::Cpu && runtime().is_ok(),
    }
}

/// The name of what runs networks on `device`: "onnxruntime" or "torch" (`clf info`,
/// table2.json).
pub fn backend_name(device: tch::Device) -> &'static str {
    if use_onnxruntime(device) {
        "onnxruntime"
    } else {
        "torch"
    }
}

/// The ONNX Runtime library clf loads: `CLF_ONNXRUNTIME`, else the wheel's (build.rs).
pub fn runtime_library() -> Option<PathBuf> {
    std::env::var_os("CLF_ONNXRUNTIME")
        .map(PathBuf::from)
        .or_else(|| option_env!("CLF_ONNXRUNTIME_DEFAULT").map(PathBuf::from))
}

/// Loads ONNX Runtime once per process; the error says which library and why.
pub fn runtime() -> std::result::Result<(), String> {
    environment(tch::get_num_threads().max(1) as usize).map(|_| ())
}

/// The size of the intra-op thread pool the process's sessions share (`None` until ONNX
/// Runtime has loaded, or when it does not): sessions of that many threads use it.
pub fn shared_pool_threads() -> Option<usize> {
    RUNTIME.get()?.as_ref().ok().map(|r| r.pool_threads)
}

static RUNTIME: OnceLock<std::result::Result<Runtime, String>> = OnceLock::new();

/// The process's ONNX Runtime: its environment, and the size of the intra-op thread pool it
/// shares among its sessions.
struct Runtime {
    env: ort::environment::Environment,
    pool_threads: usize,
}

/// The runtime, made on the first call with a shared (global) intra-op pool of `threads`.
///
/// Why one pool: each session with a pool of its own keeps its worker threads spinning for a
/// while after a run, waiting for more work. In the servo loop two sessions run one after the
/// other on the same step during the hot swap's blend, so the idle one's spinning workers take
/// the cores the other's run needs: on 2 cores such a step took 6–8 ms against 1.5 ms for the
/// two passes (docs/speed.md "One thread pool for both networks"). Sessions that ask for as
/// many threads as the pool has share it; the others get a pool of their own, as before.
fn environment(threads: usize) -> std::result::Result<&'static Runtime, String> {
    RUNTIME
        .get_or_init(|| {
            let path = runtime_library().ok_or(
                "no ONNX Runtime library: run scripts/setup (it installs the onnxruntime wheel) or set CLF_ONNXRUNTIME to a libonnxruntime.so",
            )?;
            if !path.is_file() {
                return Err(format!(
                    "{}: no such file (CLF_ONNXRUNTIME or the wheel scripts/setup installs)",
                    path.display()
                ));
            }
            let fail = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
            // The library is loaded here; the pool's options are made by it, so after.
            let builder = ort::init_from(&path).map_err(|e| fail(&e))?;
            let pool = ort::environment::GlobalThreadPoolOptions::default()
                .with_intra_threads(threads)
                .and_then(|o| o.with_inter_threads(1))
                .and_then(|o| o.with_spin_control(true))
                .map_err(|e| fail(&e))?;
            let env = builder
                .with_name("clf")
                .with_telemetry(false)
                .with_global_thread_pool(pool)
                .build()
                .map_err(|e| fail(&e))?;
            Ok(Runtime {
                env,
                pool_threads: threads,
            })
        })
        .as_ref()
        .map_err(Clone::clone)
}

/// A network's ONNX graph in an ONNX Runtime session, for batch-one inference.
pub struct OrtNet {
    session: Mutex<Session>,
    n: usize,
    joints: usize,
}

impl OrtNet {
    /// A session for `onnx` (`net::onnx::export` of an N × N network with `joints` joint
    /// features), with all graph optimisations and `threads` intra-op threads: the process's
    /// shared pool when it has that many, else a pool of the session's own.
    pub fn new(onnx: &[u8], n: usize, joints: usize, threads: usize) -> Result<Self> {
        let threads = threads.max(1);
        let rt = environment(threads).map_err(Error::OnnxRuntime)?;
        let err = |e: ort::Error| Error::OnnxRuntime(e.to_string());
        let mut builder = Session::builder(&rt.env)
            .map_err(err)?
            .with_optimization_level(ort::session::builder::GraphOptimizationLevel::Level3)
            .map_err(|e| err(e.into()))?;
        if threads != rt.pool_threads {
            builder = builder
                .with_independent_thread_pool()
                .map_err(|e| err(e.into()))?
                .with_intra_threads(threads)
                .map_err(|e| err(e.into()))?
                .with_inter_threads(1)
                .map_err(|e| err(e.into()))?;
        }
        let session = builder.commit_from_memory(onnx).map_err(err)?;
        Ok(OrtNet {
            session: Mutex::new(session),
            n,
            joints,
        })
    }

    /// A session of the network whose weights are in `vs` (`model`, N × N inputs), exported
    /// by `net::onnx::export`, with libtorch's current thread count, so `--threads` and Table
    /// II's one thread per worker apply to both backends.
    pub fn of_network(
        vs: &tch::nn::VarStore,
        model: &crate::net::ModelConfig,
        n: usize,
    ) -> Result<Self> {
        let onnx = crate::net::onnx::export(&vs.variables(), model, n)?;
        let threads = tch::get_num_threads().max(1) as usize;
        OrtNet::new(&onnx, n, model.joint_features_len(), threads)
    }

    /// The network's 7 outputs for a normalised image [3, N, N] (NCHW, row-major) and the
    /// normalised joint features.
    pub fn run(&self, image: &[f32], joints: &[f32]) -> Result<[f32; 7]> {
        let n = self.n;
        if image.len() != 3 * n * n || joints.len() != self.joints {
            return Err(Error::SizeMismatch {
                what: "ONNX network input".into(),
                input: image.len() + joints.len(),
                required: 3 * n * n + self.joints,
            });
        }
        let err = |e: ort::Error| Error::OnnxRuntime(e.to_string());
        let x = TensorRef::from_array_view(([1usize, 3, n, n], image)).map_err(err)?;
        let g = TensorRef::from_array_view(([1usize, self.joints], joints)).map_err(err)?;
        let mut session = self.session.lock().unwrap_or_else(|e| e.into_inner());
        let outputs = session
            .run(ort::inputs!["image" => x, "joints" => g])
            .map_err(err)?;
        let (_, v) = outputs["out"].try_extract_tensor::<f32>().map_err(err)?;
        let mut out = [0f32; 7];
        out.copy_from_slice(&v[..7]);
        Ok(out)
    }
}
