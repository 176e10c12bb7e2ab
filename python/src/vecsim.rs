//! `VecSim`: N twins of one scenario stepped together in Rust.

use super::*;

/// N twins of one scenario stepped together in Rust (rayon), one call per step for all:
/// what `sphere_twin.gym.SphereTwinVectorEnv` drives.
#[pyclass(module = "sphere_twin._native")]
pub(crate) struct VecSim {
    sims: Mutex<Vec<Session>>,
    /// Per twin: the run ended at the last step (it is reset at the next: autoreset
    /// "next step").
    ended: Mutex<Vec<bool>>,
    /// Per twin, its next reset's seed.
    seeds: Mutex<Vec<u64>>,
    frame_skip: usize,
    /// How many threads step the twins: the calling thread and `threads - 1` in `pool`.
    threads: usize,
    pool: Option<rayon::ThreadPool>,
    limits: ctrl::MotorLimits,
}

#[pymethods]
impl VecSim {
    /// `VecSim(scenario, n, overrides=None, axes=None, frame_skip=10, threads=None)`: `n`
    /// manually driven twins (no records kept), stepped on `threads` threads (default: the
    /// machine's cores): the calling thread and `threads - 1` workers of a pool of its own,
    /// each taking a contiguous share of the twins.
    #[new]
    #[pyo3(signature = (scenario, n, overrides=None, axes=None, frame_skip=10, threads=None))]
    fn new(
        scenario: PathBuf,
        n: usize,
        overrides: Option<&Bound<'_, PyDict>>,
        axes: Option<Vec<String>>,
        frame_skip: usize,
        threads: Option<usize>,
    ) -> PyResult<Self> {
        if n == 0 || frame_skip == 0 {
            return Err(PyValueError::new_err("n and frame_skip must be at least 1"));
        }
        let set = patch_of(overrides)?;
        let driven = axes_of(axes)?;
        let first =
            Session::new_patched(&scenario, &set, Drive::Manual { driven }, Vec::new(), false)
                .map_err(bad_input)?;
        let limits = twin::run::controllers::motor_limits(&first.prepared().robot);
        let mut sims = vec![first];
        for _ in 1..n {
            sims.push(
                Session::new_patched(&scenario, &set, Drive::Manual { driven }, Vec::new(), false)
                    .map_err(bad_input)?,
            );
        }
        let threads = threads
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |c| c.get()))
            .max(1);
        let pool = if threads > 1 {
            Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads - 1)
                    .build()
                    .map_err(|e| PyRuntimeError::new_err(e.to_string()))?,
            )
        } else {
            None
        };
        Ok(Self {
            sims: Mutex::new(sims),
            ended: Mutex::new(vec![false; n]),
            seeds: Mutex::new((0..n as u64).collect()),
            frame_skip,
            threads,
            pool,
            limits,
        })
    }

    /// Number of twins.
    #[getter]
    fn num_envs(&self) -> PyResult<usize> {
        Ok(lock(&self.sims)?.len())
    }

    /// `(torque limit N m, speed limit rev/s)` of the robot's motors.
    #[getter]
    fn motor_limits(&self) -> (f64, f64) {
        (self.limits.torque_limit_nm, self.limits.speed_limit_rps)
    }

    /// Resets every twin, twin `i` with seed `seed + i` (later autoresets count on by
    /// `n`); returns the observations `(n, OBSERVATION_LEN)`.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(
        &self,
        py: Python<'py>,
        seed: Option<u64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let mut sims = lock(&self.sims)?;
        let mut seeds = lock(&self.seeds)?;
        let mut ended = lock(&self.ended)?;
        let n = sims.len() as u64;
        for (i, (s, e)) in sims.iter_mut().zip(ended.iter_mut()).enumerate() {
            let sd = seed.map_or(seeds[i], |b| b.wrapping_add(i as u64));
            s.reset(Some(sd)).map_err(bad_input)?;
            seeds[i] = sd.wrapping_add(n);
            *e = false;
        }
        let mut obs = Array2::<f64>::zeros((sims.len(), OBSERVATION_LEN));
        for (i, s) in sims.iter_mut().enumerate() {
            let m = s.measure().map_err(step_error)?;
            let r = s.reference().map_err(step_error)?;
            observation(
                &m,
                &r,
                obs.row_mut(i)
                    .as_slice_mut()
                    .ok_or_else(|| PyRuntimeError::new_err("observation row"))?,
            );
        }
        Ok(obs.into_pyarray(py))
    }

    /// One step of every twin: torques `(n, 2)` in N m held for `frame_skip` twin steps
    /// (a twin whose run ended at the last call is reset instead: its torques are
    /// ignored). Returns `(observations (n, OBSERVATION_LEN), terminated (n,), truncated
    /// (n,), reset (n,))`: terminated on a loss of control or divergence, truncated at the
    /// scenario's duration, `reset` marking the twins that were reset by this call.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &self,
        py: Python<'py>,
        torques_nm: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
    )> {
        let mut sims = lock(&self.sims)?;
        let mut ended = lock(&self.ended)?;
        let mut seeds = lock(&self.seeds)?;
        let n = sims.len();
        let u = torques_nm.as_array();
        if u.shape() != [n, 2] {
            return Err(PyValueError::new_err(format!(
                "torques: shape {:?}, expected ({n}, 2)",
                u.shape()
            )));
        }
        if u.iter().any(|x| !x.is_finite()) {
            return Err(PyValueError::new_err("torques: every entry must be finite"));
        }
        let u: Vec<[f64; 2]> = u.outer_iter().map(|r| [r[0], r[1]]).collect();
        let frame_skip = self.frame_skip;
        let mut results: Vec<TwinStep> = vec![Err(String::new()); n];
        let share = n.div_ceil(self.threads.min(n));
        let (sims, ended, seeds): (&mut [Session], &mut [bool], &mut [u64]) =
            (&mut sims, &mut ended, &mut seeds);
        py.detach(|| {
            let mut chunks = sims
                .chunks_mut(share)
                .zip(ended.chunks_mut(share))
                .zip(seeds.chunks_mut(share))
                .zip(u.chunks(share))
                .zip(results.chunks_mut(share));
            let first = chunks.next();
            match &self.pool {
                // The other shares on the pool's workers, the first on this thread (no hop
                // to a worker and back for it), all done when the scope ends.
                Some(pool) => pool.in_place_scope(|scope| {
                    for ((((s, e), sd), u), out) in chunks {
                        scope.spawn(move |_| step_share(s, e, sd, u, out, n, frame_skip));
                    }
                    if let Some(((((s, e), sd), u), out)) = first {
                        step_share(s, e, sd, u, out, n, frame_skip);
                    }
                }),
                None => {
                    for ((((s, e), sd), u), out) in first.into_iter().chain(chunks) {
                        step_share(s, e, sd, u, out, n, frame_skip);
                    }
                }
            }
        });
        let mut obs = Array2::<f64>::zeros((n, OBSERVATION_LEN));
        let mut term = vec![false; n];
        let mut trunc = vec![false; n];
        let mut reset = vec![false; n];
        for (i, r) in results.into_iter().enumerate() {
            let (o, a, b, c) = r.map_err(PyRuntimeError::new_err)?;
            obs.row_mut(i).iter_mut().zip(o).for_each(|(d, v)| *d = v);
            term[i] = a;
            trunc[i] = b;
            reset[i] = c;
        }
        Ok((
            obs.into_pyarray(py),
            PyArray1::from_vec(py, term),
            PyArray1::from_vec(py, trunc),
            PyArray1::from_vec(py, reset),
        ))
    }
}

/// What one twin's step gave: its observation, terminated, truncated, reset by this call.
type TwinStep = Result<([f64; OBSERVATION_LEN], bool, bool, bool), String>;

/// [`step_one`] for a contiguous share of the twins, into `out`.
pub(crate) fn step_share(
    sims: &mut [Session],
    ended: &mut [bool],
    seeds: &mut [u64],
    u: &[[f64; 2]],
    out: &mut [TwinStep],
    n: usize,
    frame_skip: usize,
) {
    for i in 0..sims.len() {
        out[i] = step_one(
            &mut sims[i],
            &mut ended[i],
            &mut seeds[i],
            &u[i],
            n,
            frame_skip,
        );
    }
}

/// One twin's part of [`VecSim::step`]: reset if its run ended at the last call, else the
/// torques held for `frame_skip` steps; then its observation and flags.
pub(crate) fn step_one(
    s: &mut Session,
    ended: &mut bool,
    seed: &mut u64,
    u: &[f64; 2],
    n: usize,
    frame_skip: usize,
) -> TwinStep {
    let mut was_reset = false;
    if *ended {
        s.reset(Some(*seed)).map_err(|x| x.to_string())?;
        *seed = seed.wrapping_add(n as u64);
        *ended = false;
        was_reset = true;
    } else {
        s.apply(ctrl::MotorTorques::from_array(*u))
            .map_err(|x| x.to_string())?;
        s.step(frame_skip).map_err(|x| x.to_string())?;
    }
    let st = s.status();
    let terminated = st.lost.is_some() || st.diverged.is_some();
    let truncated = st.finished && !terminated;
    *ended = terminated || truncated;
    let (m, r) = match (s.measure(), s.reference()) {
        (Ok(m), Ok(r)) => (m, r),
        _ => s.last_reading().ok_or("no reading")?,
    };
    let mut o = [0.0; OBSERVATION_LEN];
    observation(&m, &r, &mut o);
    Ok((o, terminated, truncated, was_reset))
}
