//! `manus._manus`: the Python face of manus. Every function here is a thin call into the
//! `manus` library (its front door: `ModelSource`, `Simulator`, `sink::write_simulation`,
//! `surgery`, `recording`), with numpy arrays in and out. Errors become Python exceptions by
//! their kind: bad input is `ValueError`, an I/O failure `OSError`; nothing panics across the
//! boundary (shapes and values are checked before they reach the library).

use std::path::PathBuf;
use std::sync::Arc;

use manus::anatomy::Model as RsModel;
use manus::input::motions::{self, TableOptions};
use manus::input::sto::StoTable;
use manus::input::trajectory::Trajectory;
use manus::kinematics::{kinematics_at, KinematicsData};
use manus::output::results::ResultOptions;
use manus::sim::simulate::joint_torques;
use manus::sim::simulate::Trial;
use manus::sim::simulate::{Frame as RsFrame, SimConfig, Simulator as RsSimulator};
use manus::{Error, ErrorKind, LoadedModel, ModelSource};
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::{PyImportError, PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{IntoPyDict, PyDict, PyList};

/// Lengths (muscles,) and moment arms (DoF, muscles).
type LengthsAndArms<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>);
/// Time (frames,), muscle names, activations (frames, muscles).
type EmgResult<'py> = (
    Bound<'py, PyArray1<f64>>,
    Vec<String>,
    Bound<'py, PyArray2<f64>>,
);
/// A to_pandas column group: quantity, names, values (frames, names).
type ColumnGroup<'a, 'py> = (&'a str, &'a [String], Bound<'py, PyArray2<f64>>);

/// A manus error as the Python exception of its kind.
fn py_err(e: impl Into<Error>) -> PyErr {
    let e: Error = e.into();
    match e.kind() {
        ErrorKind::Io => PyOSError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

fn value_error(message: impl Into<String>) -> PyErr {
    PyValueError::new_err(message.into())
}

/// `[frames][n]` rows as a (frames, n) array.
fn matrix<'py>(
    py: Python<'py>,
    rows: impl Iterator<Item = Vec<f64>>,
    n: usize,
) -> Bound<'py, PyArray2<f64>> {
    let data: Vec<f64> = rows.flatten().collect();
    let frames = data.len().checked_div(n).unwrap_or(0);
    Array2::from_shape_vec((frames, n), data)
        .expect("every row has n values")
        .into_pyarray(py)
}

/// A 1-D float array of exactly `n` finite values, named `what` in errors.
fn vector(a: &PyReadonlyArray1<'_, f64>, n: usize, what: &str) -> PyResult<Vec<f64>> {
    let v = a.as_array();
    if v.len() != n {
        return Err(value_error(format!(
            "{what}: {} values given, the model has {n} DoF",
            v.len()
        )));
    }
    if let Some(k) = v.iter().position(|x| !x.is_finite()) {
        return Err(value_error(format!(
            "{what}[{k}] = {} is not a finite number",
            v[k]
        )));
    }
    Ok(v.to_vec())
}

/// A 2-D float array of shape (frames, n), finite, as rows, named `what` in errors.
fn rows(a: &PyReadonlyArray2<'_, f64>, n: usize, what: &str) -> PyResult<Vec<Vec<f64>>> {
    let v = a.as_array();
    if v.ncols() != n {
        return Err(value_error(format!(
            "{what}: shape ({}, {}), expected (frames, {n}): one column per DoF",
            v.nrows(),
            v.ncols()
        )));
    }
    let mut out = Vec::with_capacity(v.nrows());
    for (f, row) in v.rows().into_iter().enumerate() {
        if let Some(k) = row.iter().position(|x| !x.is_finite()) {
            return Err(value_error(format!(
                "{what}[{f}, {k}] = {} is not a finite number",
                row[k]
            )));
        }
        out.push(row.to_vec());
    }
    Ok(out)
}

/// A settings enum from its option name (`FromStr`: the names the command line takes).
fn option<T>(key: &str, text: &str) -> PyResult<T>
where
    T: std::str::FromStr<Err = manus::optim::UnknownOption>,
{
    text.parse()
        .map_err(|e| value_error(format!("config `{key}`: {e}")))
}

/// A simulation config from keyword settings (None: the defaults).
fn config_from(settings: Option<&Bound<'_, PyDict>>) -> PyResult<SimConfig> {
    let mut c = SimConfig::default();
    let Some(d) = settings else {
        return Ok(c);
    };
    for (key, value) in d.iter() {
        let key: String = key.extract()?;
        let text = || -> PyResult<String> {
            value
                .extract::<String>()
                .map_err(|_| value_error(format!("config `{key}` takes a string")))
        };
        match key.as_str() {
            "gravity" => {
                let g: Vec<f64> = value
                    .extract()
                    .map_err(|_| value_error("config `gravity` takes three numbers [m/s^2]"))?;
                c.gravity = <[f64; 3]>::try_from(g.as_slice())
                    .map_err(|_| value_error("config `gravity` takes three numbers [m/s^2]"))?;
            }
            "solver" => c.solver = option(&key, &text()?)?,
            "bounds" => c.bounds = option(&key, &text()?)?,
            "criterion" => c.criterion = option(&key, &text()?)?,
            "strain_mode" => c.strain_mode = option(&key, &text()?)?,
            "reserve_cost" => {
                c.reserve_cost = value
                    .extract::<Option<f64>>()
                    .map_err(|_| value_error("config `reserve_cost` takes a number or None"))?;
            }
            "joint_stops" => {
                c.joint_stops = value
                    .extract::<bool>()
                    .map_err(|_| value_error("config `joint_stops` takes True or False"))?;
            }
            "settle" => {
                c.settle = value
                    .extract::<bool>()
                    .map_err(|_| value_error("config `settle` takes True or False"))?;
            }
            other => {
                return Err(value_error(format!(
                    "unknown config setting `{other}`; the settings are gravity, solver, bounds, criterion, strain_mode, reserve_cost, joint_stops, settle"
                )))
            }
        }
    }
    c.check().map_err(py_err)?;
    Ok(c)
}

/// A musculoskeletal model: bodies, DoF, muscles with their paths and parameters.
#[pyclass(module = "manus", frozen)]
struct Model {
    loaded: LoadedModel,
}

impl Model {
    fn rs(&self) -> &Arc<RsModel> {
        &self.loaded.model
    }

    fn with_operations(&self, ops: &[manus::anatomy::surgery::Operation]) -> PyResult<Model> {
        let spec = manus::study::surgery::operate(&self.loaded.spec, ops).map_err(py_err)?;
        let model = manus::anatomy::compile(&spec).map_err(|source| {
            py_err(manus::input::source::ModelLoadError::InvalidModel {
                origin: self.loaded.origin.clone(),
                source,
            })
        })?;
        Ok(Model {
            loaded: LoadedModel {
                spec,
                model: Arc::new(model),
                origin: format!("{} after {} operation(s)", self.loaded.origin, ops.len()),
                warnings: self.loaded.warnings.clone(),
            },
        })
    }

    fn from_source(source: ModelSource) -> PyResult<Model> {
        Ok(Model {
            loaded: source.load().map_err(py_err)?,
        })
    }
}

#[pymethods]
impl Model {
    /// The default model, hand38 (24 DoF, 38 muscles: the paper's roster).
    #[staticmethod]
    fn default() -> PyResult<Model> {
        Model::from_source(ModelSource::Default)
    }

    /// A model shipped inside manus, by name (`manus.builtin_models()`: hand38, hand42).
    #[staticmethod]
    fn builtin(name: &str) -> PyResult<Model> {
        Model::from_source(ModelSource::Builtin(name.to_string()))
    }

    /// A RON model file (an AnatomySpec, like fixtures/models/hand38.ron).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Model> {
        Model::from_source(ModelSource::File(path))
    }

    /// A MuJoCo XML model (the MyoSuite subset), optionally only the subtree of body `root`
    /// and only the joints `dofs` (["hand24"]: the mission's 24 DoF); the others are locked
    /// at 0 clipped into range.
    #[staticmethod]
    #[pyo3(signature = (path, root=None, dofs=None))]
    fn from_mjcf(
        path: PathBuf,
        root: Option<String>,
        dofs: Option<Vec<String>>,
    ) -> PyResult<Model> {
        Model::from_source(ModelSource::Mjcf { path, root, dofs })
    }

    /// An OpenSim 4 model file (.osim), imported (the subset in docs/opensim.md; `import_notes`
    /// says what was left out).
    #[staticmethod]
    fn from_osim(path: PathBuf) -> PyResult<Model> {
        Model::from_source(ModelSource::Osim(path))
    }

    /// The model's name.
    #[getter]
    fn name(&self) -> String {
        self.rs().name().to_string()
    }

    /// Where the model came from.
    #[getter]
    fn origin(&self) -> String {
        self.loaded.origin.clone()
    }

    /// What an import (MJCF or OpenSim) left out or adjusted (empty otherwise).
    #[getter]
    fn import_notes(&self) -> Vec<String> {
        self.loaded.warnings.clone()
    }

    /// Number of DoF.
    #[getter]
    fn n_dof(&self) -> usize {
        self.rs().n_dof()
    }

    /// Number of muscles.
    #[getter]
    fn n_muscles(&self) -> usize {
        self.rs().n_muscles()
    }

    /// DoF names, in the order of every q vector and torque column.
    #[getter]
    fn dof_names(&self) -> Vec<String> {
        self.rs().joint_name().to_vec()
    }

    /// Muscle names, in the order of every force column.
    #[getter]
    fn muscle_names(&self) -> Vec<String> {
        self.rs().muscle_name().to_vec()
    }

    /// DoF ranges, shape (n_dof, 2): [min, max] in radians.
    #[getter]
    fn dof_ranges<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix(py, self.rs().joint_range().iter().map(|r| r.to_vec()), 2)
    }

    /// Muscle parameters as a dict of arrays (one value per muscle): f_max [N],
    /// optimal_fiber_length [m], tendon_slack_length [m], pennation [rad], ia (Walter's
    /// constant), and source (text).
    fn muscles<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let m = self.rs();
        let d = PyDict::new(py);
        d.set_item("name", m.muscle_name().to_vec())?;
        d.set_item("f_max", m.muscle_f_max().to_vec().into_pyarray(py))?;
        d.set_item(
            "optimal_fiber_length",
            m.muscle_optimal_fiber_length().to_vec().into_pyarray(py),
        )?;
        d.set_item(
            "tendon_slack_length",
            m.muscle_tendon_slack_length().to_vec().into_pyarray(py),
        )?;
        d.set_item("pennation", m.muscle_pennation().to_vec().into_pyarray(py))?;
        d.set_item("ia", m.muscle_ia().to_vec().into_pyarray(py))?;
        d.set_item("source", m.muscle_source().to_vec())?;
        Ok(d)
    }

    /// The neutral posture [rad]: every DoF at 0 clipped into its range.
    fn neutral_posture<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.rs().neutral_posture().into_pyarray(py)
    }

    /// A posture [rad] from DoF angles in degrees over the neutral posture: a dict
    /// {"mcp2_flexion": 45} or the command line's text "mcp2_flexion=45,flexion=-20".
    fn posture<'py>(
        &self,
        py: Python<'py>,
        degrees: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let text = if let Ok(t) = degrees.extract::<String>() {
            t
        } else {
            let d = degrees.cast::<PyDict>().map_err(|_| {
                value_error("posture: give a dict {name: degrees} or 'name=deg,...'")
            })?;
            let mut items = Vec::new();
            for (k, v) in d.iter() {
                items.push(format!(
                    "{}={}",
                    k.extract::<String>()?,
                    v.extract::<f64>()?
                ));
            }
            items.join(",")
        };
        let q = manus::input::posture::parse_assignments(self.rs(), &text).map_err(py_err)?;
        Ok(q.into_pyarray(py))
    }

    /// The posture a relaxed hand takes (`manus model relaxed`): where the passive joint
    /// moments, the muscles' passive forces and `gravity` [m/s^2] balance with every
    /// activation at 0, found from posture `q` [rad] (default neutral) by moving the DoFs
    /// named in `dofs` (default: those with a passive joint element or band). A dict: `q`, the
    /// whole posture [rad]; `dofs`, the names moved; `residual`, what is left unbalanced at
    /// each [N m] (at a DoF resting on an end of its range, that end's reaction); `at_limit`;
    /// `iterations`.
    #[pyo3(signature = (q=None, dofs=None, gravity=(0.0, 0.0, -9.81)))]
    fn relaxed_posture<'py>(
        &self,
        py: Python<'py>,
        q: Option<PyReadonlyArray1<'py, f64>>,
        dofs: Option<Vec<String>>,
        gravity: (f64, f64, f64),
    ) -> PyResult<Bound<'py, PyDict>> {
        let m = self.rs();
        let start = match q {
            Some(q) => vector(&q, m.n_dof(), "q")?,
            None => m.neutral_posture(),
        };
        let dofs = match dofs {
            Some(names) => manus::sim::relaxed::dofs_named(m, &names.join(",")).map_err(py_err)?,
            None => manus::sim::relaxed::passive_dofs(m),
        };
        let r = manus::sim::relaxed::relaxed_posture(
            m,
            &start,
            &dofs,
            [gravity.0, gravity.1, gravity.2],
            &manus::muscle::MuscleConstants::PAPER,
        )
        .map_err(py_err)?;
        let d = PyDict::new(py);
        d.set_item("q", r.q.into_pyarray(py))?;
        d.set_item(
            "dofs",
            r.dofs
                .iter()
                .map(|&j| m.joint_name()[j].clone())
                .collect::<Vec<_>>(),
        )?;
        d.set_item("residual", r.residual.into_pyarray(py))?;
        d.set_item("at_limit", r.at_limit)?;
        d.set_item("iterations", r.iterations)?;
        Ok(d)
    }

    /// Musculotendon lengths [m] (n_muscles,) and moment arms r = -dL/dq [m] (n_dof,
    /// n_muscles) at posture `q` [rad] (n_dof,).
    fn moment_arms<'py>(
        &self,
        py: Python<'py>,
        q: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<LengthsAndArms<'py>> {
        let m = self.rs();
        let q = vector(&q, m.n_dof(), "q")?;
        let mut data = KinematicsData::new(m);
        kinematics_at(m, &mut data, &q).map_err(py_err)?;
        let r = data.moment_arm();
        let arms = Array2::from_shape_fn((m.n_dof(), m.n_muscles()), |(j, i)| r[(j, i)]);
        Ok((
            data.muscle_length().to_vec().into_pyarray(py),
            arms.into_pyarray(py),
        ))
    }

    /// Joint torques [N m] by inverse dynamics for postures q, velocities qd and
    /// accelerations qdd, each (frames, n_dof) or (n_dof,) [rad, rad/s, rad/s^2], under
    /// `gravity` [m/s^2] in the model's world frame, with the external loads of a RON loads
    /// file (`loads`, as `manus simulate --loads`: site forces, wrenches, contacts with time
    /// windows) at the frames' `time` [s] (frames,). Same shape as q.
    #[pyo3(signature = (q, qd, qdd, gravity=(0.0, 0.0, -9.81), loads=None, time=None))]
    #[allow(clippy::too_many_arguments)]
    fn inverse_dynamics<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        qdd: &Bound<'py, PyAny>,
        gravity: (f64, f64, f64),
        loads: Option<PathBuf>,
        time: Option<PyReadonlyArray1<'py, f64>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let m = self.rs();
        let n = m.n_dof();
        let one = q.extract::<PyReadonlyArray1<'py, f64>>().is_ok();
        let take = |a: &Bound<'py, PyAny>, what: &str| -> PyResult<Vec<Vec<f64>>> {
            if let Ok(v) = a.extract::<PyReadonlyArray1<'py, f64>>() {
                Ok(vec![vector(&v, n, what)?])
            } else if let Ok(v) = a.extract::<PyReadonlyArray2<'py, f64>>() {
                rows(&v, n, what)
            } else {
                Err(value_error(format!(
                    "{what}: give a float array of shape (n_dof,) or (frames, n_dof)"
                )))
            }
        };
        let (q, qd, qdd) = (take(q, "q")?, take(qd, "qd")?, take(qdd, "qdd")?);
        if qd.len() != q.len() || qdd.len() != q.len() {
            return Err(value_error(format!(
                "q, qd and qdd have {}, {} and {} frames; give the same number",
                q.len(),
                qd.len(),
                qdd.len()
            )));
        }
        let frames = q.len();
        let time = match (&loads, time) {
            (_, Some(t)) => {
                let t = t.as_array();
                if t.len() != frames || t.iter().any(|x| !x.is_finite()) {
                    return Err(value_error(format!(
                        "time: give {frames} finite times [s], one per frame ({} given)",
                        t.len()
                    )));
                }
                t.to_vec()
            }
            (Some(_), None) => {
                return Err(value_error(
                    "loads need time=, the frames' times [s] (the loads have time windows)",
                ))
            }
            (None, None) => vec![0.0; frames],
        };
        let mut t = Trajectory {
            name: "python".into(),
            time,
            q,
            qd,
            qdd,
            loads: vec![Vec::new(); frames],
            warnings: Vec::new(),
        };
        if let Some(path) = loads {
            manus::input::loads::read(&path, m)
                .map_err(py_err)?
                .add_to(&mut t);
        }
        let g = manus::nalgebra::Vector3::new(gravity.0, gravity.1, gravity.2);
        let tau = joint_torques(m, &t, &g).map_err(py_err)?;
        if one {
            Ok(tau[0].clone().into_pyarray(py).into_any())
        } else {
            Ok(matrix(py, tau.into_iter(), n).into_any())
        }
    }

    /// A new model: this one after surgical `operations`, a RON list such as
    /// `[Scale(muscle: "FDS2", factor: 1.2), Disable(muscle: "EPL")]` (Scale, Disable,
    /// Transfer, Tension; see fixtures/transfers/README.md).
    fn operate(&self, operations: &str) -> PyResult<Model> {
        let ops: Vec<manus::anatomy::surgery::Operation> =
            ron::from_str(operations).map_err(|e| value_error(format!("operations: {e}")))?;
        self.with_operations(&ops)
    }

    /// A new model with each named muscle's f_max multiplied by its factor (> 0), e.g.
    /// {"FDS2": 1.2, "EDC": 0.8}.
    fn scale_fmax(&self, factors: std::collections::BTreeMap<String, f64>) -> PyResult<Model> {
        let ops: Vec<_> = factors
            .into_iter()
            .map(|(muscle, factor)| manus::anatomy::surgery::Operation::Scale { muscle, factor })
            .collect();
        self.with_operations(&ops)
    }

    fn __repr__(&self) -> String {
        format!(
            "<manus.Model {}: {} DoF, {} muscles>",
            self.rs().name(),
            self.rs().n_dof(),
            self.rs().n_muscles()
        )
    }
}

/// A movement as frames: a built-in name, a file (.ron, .mot, .sto, .csv), or an array of
/// joint angles (frames, n_dof) [rad] with its time step `dt` [s].
fn trajectory_of(
    model: &RsModel,
    motion: &Bound<'_, PyAny>,
    dt: Option<f64>,
    clamp: bool,
) -> PyResult<Trajectory> {
    if let Ok(name) = motion.extract::<String>() {
        let options = TableOptions {
            csv_in_degrees: false,
            clamp,
        };
        return motions::load(&name, model, options).map_err(py_err);
    }
    if let Ok(path) = motion.extract::<PathBuf>() {
        let name = path.to_string_lossy().into_owned();
        let options = TableOptions {
            csv_in_degrees: false,
            clamp,
        };
        return motions::load(&name, model, options).map_err(py_err);
    }
    let q: PyReadonlyArray2<'_, f64> = motion.extract().map_err(|_| {
        value_error("motion: give a built-in name, a file path, or joint angles of shape (frames, n_dof) in radians with dt")
    })?;
    let dt = dt.ok_or_else(|| value_error("motion as an array needs dt, the time step [s]"))?;
    if !(dt.is_finite() && dt > 0.0) {
        return Err(value_error(format!(
            "dt = {dt}: the time step must be a positive number of seconds"
        )));
    }
    let rows = rows(&q, model.n_dof(), "motion")?;
    let table = StoTable {
        name: "python motion".into(),
        in_degrees: false,
        columns: model.joint_name().to_vec(),
        time: (0..rows.len()).map(|k| k as f64 * dt).collect(),
        rows,
    };
    Trajectory::from_table(&table, model, clamp).map_err(|e| value_error(e.to_string()))
}

/// A simulated movement: per frame the muscle forces, activations and strains, the joint
/// torques, the passive moments and the reserve torques, as numpy arrays (frames, muscles) or
/// (frames, DoF) with their column names.
#[pyclass(module = "manus", frozen)]
struct SimulationResult {
    model: Arc<RsModel>,
    origin: String,
    config: SimConfig,
    trial: Trial,
}

impl SimulationResult {
    fn per_muscle<'py>(
        &self,
        py: Python<'py>,
        get: fn(&RsFrame) -> &Vec<f64>,
    ) -> Bound<'py, PyArray2<f64>> {
        let n = self.model.n_muscles();
        matrix(py, self.trial.frames.iter().map(|f| get(f).clone()), n)
    }

    fn per_dof<'py>(
        &self,
        py: Python<'py>,
        get: fn(&RsFrame) -> &Vec<f64>,
    ) -> Bound<'py, PyArray2<f64>> {
        let n = self.model.n_dof();
        matrix(py, self.trial.frames.iter().map(|f| get(f).clone()), n)
    }
}

#[pymethods]
impl SimulationResult {
    /// The movement's name.
    #[getter]
    fn name(&self) -> String {
        self.trial.name.clone()
    }

    /// Frame times [s], (frames,).
    #[getter]
    fn time<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let t: Vec<f64> = self.trial.frames.iter().map(|f| f.time).collect();
        t.into_pyarray(py)
    }

    /// Muscle names, the columns of every per-muscle array.
    #[getter]
    fn muscle_names(&self) -> Vec<String> {
        self.model.muscle_name().to_vec()
    }

    /// DoF names, the columns of every per-DoF array.
    #[getter]
    fn dof_names(&self) -> Vec<String> {
        self.model.joint_name().to_vec()
    }

    /// Muscle forces [N], (frames, muscles).
    #[getter]
    fn forces<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.per_muscle(py, |f| &f.force)
    }

    /// Activations [0-1], (frames, muscles).
    #[getter]
    fn activations<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.per_muscle(py, |f| &f.activation)
    }

    /// Fibre strains (l - l0(a)) / l0(a), (frames, muscles).
    #[getter]
    fn strains<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.per_muscle(py, |f| &f.strain)
    }

    /// Musculotendon lengths [m], (frames, muscles).
    #[getter]
    fn lengths<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.per_muscle(py, |f| &f.length)
    }

    /// Joint angles [rad], (frames, DoF).
    #[getter]
    fn q<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.per_dof(py, |f| &f.q)
    }

    /// Inverse-dynamics joint torques [N m], (frames, DoF).
    #[getter]
    fn torques<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.per_dof(py, |f| &f.torque)
    }

    /// Passive joint moments [N m], (frames, DoF).
    #[getter]
    fn passive_torques<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.per_dof(py, |f| &f.passive_torque)
    }

    /// Joint stop reactions [N m], (frames, DoF); zero where no joint rests on a stop.
    #[getter]
    fn stop_torques<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.per_dof(py, |f| &f.stop_torque)
    }

    /// How far each joint settled from the movement's angle [rad], (frames, DoF); zero at
    /// joints the model does not let settle. The hand's posture is `q + drift`.
    #[getter]
    fn drift<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.per_dof(py, |f| &f.drift)
    }

    /// What the drift changes the passive moments by [N m], (frames, DoF): muscles, passive
    /// moments, settle torques, stops and reserves make the inverse-dynamics torques.
    #[getter]
    fn settle_torques<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.per_dof(py, |f| &f.settle_torque)
    }

    /// Reserve torques [N m], (frames, DoF); zero where the muscles made the torques.
    #[getter]
    fn reserves<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.per_dof(py, |f| &f.reserve)
    }

    /// Each frame's static-optimisation status (Solved, SolvedWithReserves, ...).
    #[getter]
    fn status(&self) -> Vec<&'static str> {
        self.trial.frames.iter().map(|f| f.status.name()).collect()
    }

    /// How many frames ended with each status.
    fn status_counts(&self) -> std::collections::BTreeMap<&'static str, usize> {
        self.trial.status_counts()
    }

    /// Frames whose static solve needed reserve torques.
    #[getter]
    fn frames_with_reserves(&self) -> usize {
        self.trial.frames_with_reserves()
    }

    /// Writes the files `manus simulate` writes (OpenSim .sto tables, summary.json,
    /// reserves_explained.csv, SVG plots) into folder `out`; returns their paths.
    #[pyo3(signature = (out, moment_arms=false, muscles=None))]
    fn write(
        &self,
        py: Python<'_>,
        out: PathBuf,
        moment_arms: bool,
        muscles: Option<Vec<String>>,
    ) -> PyResult<Vec<PathBuf>> {
        let options = ResultOptions {
            moment_arms,
            muscles: muscles.unwrap_or_default(),
            model_origin: self.origin.clone(),
        };
        let (model, config, trial) = (&self.model, &self.config, &self.trial);
        py.detach(|| manus::output::sink::write_simulation(&out, model, config, trial, &options))
            .map(|done| done.written)
            .map_err(py_err)
    }

    /// A pandas DataFrame indexed by time whose columns are (quantity, name): forces,
    /// activations, strains (per muscle), torques, passive_torques, stop_torques, reserves (per
    /// DoF), and status. Needs pandas.
    fn to_pandas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let pd = py
            .import("pandas")
            .map_err(|_| PyImportError::new_err("to_pandas needs pandas: pip install pandas"))?;
        let data = PyDict::new(py);
        let muscles = self.model.muscle_name();
        let dofs = self.model.joint_name();
        let columns: [ColumnGroup<'_, 'py>; 7] = [
            ("forces", muscles, self.forces(py)),
            ("activations", muscles, self.activations(py)),
            ("strains", muscles, self.strains(py)),
            ("torques", dofs, self.torques(py)),
            ("passive_torques", dofs, self.passive_torques(py)),
            ("stop_torques", dofs, self.stop_torques(py)),
            ("reserves", dofs, self.reserves(py)),
        ];
        let numpy = py.import("numpy")?;
        for (quantity, names, array) in columns {
            for (k, name) in names.iter().enumerate() {
                let column = numpy.call_method1(
                    "ascontiguousarray",
                    (array.call_method1("__getitem__", ((py.Ellipsis(), k),))?,),
                )?;
                data.set_item((quantity, name.as_str()), column)?;
            }
        }
        data.set_item(("status", ""), PyList::new(py, self.status())?)?;
        let index = pd.call_method(
            "Index",
            (self.time(py),),
            Some(&[("name", "time")].into_py_dict(py)?),
        )?;
        let kwargs = PyDict::new(py);
        kwargs.set_item("index", index)?;
        pd.call_method("DataFrame", (data,), Some(&kwargs))
    }

    fn __repr__(&self) -> String {
        format!(
            "<manus.SimulationResult `{}`: {} frames, {} with reserves>",
            self.trial.name,
            self.trial.frames.len(),
            self.trial.frames_with_reserves()
        )
    }
}

/// Simulates `motion` on `model`: a built-in name, a file, or joint angles (frames, n_dof)
/// [rad] with `dt` [s]. `config`: settings as keywords (gravity, solver, bounds, criterion,
/// strain_mode, reserve_cost, joint_stops); `loads`: a RON loads file; `clamp`: clamp table
/// angles outside a DoF's range instead of failing. Runs without the GIL.
#[pyfunction]
#[pyo3(signature = (model, motion, dt=None, config=None, loads=None, clamp=false))]
fn simulate(
    py: Python<'_>,
    model: &Model,
    motion: &Bound<'_, PyAny>,
    dt: Option<f64>,
    config: Option<&Bound<'_, PyDict>>,
    loads: Option<PathBuf>,
    clamp: bool,
) -> PyResult<SimulationResult> {
    let config = config_from(config)?;
    let m = Arc::clone(model.rs());
    let mut t = trajectory_of(&m, motion, dt, clamp)?;
    if let Some(path) = loads {
        manus::input::loads::read(&path, &m)
            .map_err(py_err)?
            .add_to(&mut t);
    }
    let trial = py
        .detach(|| -> Result<Trial, Error> {
            let mut sim = RsSimulator::new(Arc::clone(&m), config.clone())?;
            Ok(sim.run(&t)?)
        })
        .map_err(py_err)?;
    Ok(SimulationResult {
        model: m,
        origin: model.loaded.origin.clone(),
        config,
        trial,
    })
}

/// One simulated frame, as `Simulator.step` returns it.
#[pyclass(module = "manus", frozen)]
struct Frame {
    frame: RsFrame,
}

#[pymethods]
impl Frame {
    /// Frame time [s].
    #[getter]
    fn time(&self) -> f64 {
        self.frame.time
    }
    /// Muscle forces [N], (muscles,).
    #[getter]
    fn forces<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        Array1::from(self.frame.force.clone()).into_pyarray(py)
    }
    /// Activations [0-1], (muscles,).
    #[getter]
    fn activations<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        Array1::from(self.frame.activation.clone()).into_pyarray(py)
    }
    /// Fibre strains, (muscles,).
    #[getter]
    fn strains<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        Array1::from(self.frame.strain.clone()).into_pyarray(py)
    }
    /// Inverse-dynamics torques [N m], (DoF,).
    #[getter]
    fn torques<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        Array1::from(self.frame.torque.clone()).into_pyarray(py)
    }
    /// Passive joint moments [N m], (DoF,).
    #[getter]
    fn passive_torques<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        Array1::from(self.frame.passive_torque.clone()).into_pyarray(py)
    }
    /// Joint stop reactions [N m], (DoF,).
    #[getter]
    fn stop_torques<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        Array1::from(self.frame.stop_torque.clone()).into_pyarray(py)
    }
    /// How far each joint settled from the movement's angle [rad], (DoF,).
    #[getter]
    fn drift<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        Array1::from(self.frame.drift.clone()).into_pyarray(py)
    }
    /// What the drift changes the passive moments by [N m], (DoF,).
    #[getter]
    fn settle_torques<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        Array1::from(self.frame.settle_torque.clone()).into_pyarray(py)
    }
    /// Reserve torques [N m], (DoF,).
    #[getter]
    fn reserves<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        Array1::from(self.frame.reserve.clone()).into_pyarray(py)
    }
    /// The static-optimisation status.
    #[getter]
    fn status(&self) -> &'static str {
        self.frame.status.name()
    }
    /// Time the Rust pipeline took for this frame [s] (all stages; the rest of a `step` call
    /// is the Python binding's overhead).
    #[getter]
    fn compute_seconds(&self) -> f64 {
        self.frame.times.total().as_secs_f64()
    }
    fn __repr__(&self) -> String {
        format!(
            "<manus.Frame t = {} s: {}>",
            self.frame.time,
            self.frame.status.name()
        )
    }
}

/// A simulator for real-time loops: `step(q, qd, qdd)` computes one frame (kinematics,
/// inverse dynamics, static optimisation, activations) without the GIL; it keeps warm starts
/// from frame to frame (`reset()` forgets them).
#[pyclass(module = "manus")]
struct Simulator {
    sim: RsSimulator,
    n_dof: usize,
    time: f64,
}

#[pymethods]
impl Simulator {
    #[new]
    #[pyo3(signature = (model, config=None))]
    fn new(model: &Model, config: Option<&Bound<'_, PyDict>>) -> PyResult<Simulator> {
        let config = config_from(config)?;
        let sim = RsSimulator::new(Arc::clone(model.rs()), config).map_err(py_err)?;
        Ok(Simulator {
            sim,
            n_dof: model.rs().n_dof(),
            time: 0.0,
        })
    }

    /// One frame at posture q [rad], velocity qd [rad/s] and acceleration qdd [rad/s^2], each
    /// (n_dof,) (qd, qdd: zero if omitted), at `time` [s] (default: the previous plus 0.01).
    #[pyo3(signature = (q, qd=None, qdd=None, time=None))]
    fn step(
        &mut self,
        py: Python<'_>,
        q: PyReadonlyArray1<'_, f64>,
        qd: Option<PyReadonlyArray1<'_, f64>>,
        qdd: Option<PyReadonlyArray1<'_, f64>>,
        time: Option<f64>,
    ) -> PyResult<Frame> {
        let n = self.n_dof;
        let q = vector(&q, n, "q")?;
        let qd = match qd {
            Some(a) => vector(&a, n, "qd")?,
            None => vec![0.0; n],
        };
        let qdd = match qdd {
            Some(a) => vector(&a, n, "qdd")?,
            None => vec![0.0; n],
        };
        let t = time.unwrap_or(self.time + 0.01);
        if !t.is_finite() {
            return Err(value_error(format!("time = {t} is not a finite number")));
        }
        self.time = t;
        let sim = &mut self.sim;
        let frame = py
            .detach(|| sim.step(t, &q, &qd, &qdd, &[]).cloned())
            .map_err(py_err)?;
        Ok(Frame { frame })
    }

    /// Forgets the previous frames (warm starts), as for a new movement.
    fn reset(&mut self) {
        self.sim.reset();
        self.time = 0.0;
    }
}

/// The three arms of a tendon-transfer study (original, lesioned, transferred), each a
/// SimulationResult, and the study's report files.
#[pyclass(module = "manus", frozen)]
struct TransferStudy {
    procedure: manus::study::surgery::Procedure,
    arms: Vec<manus::study::surgery::Arm>,
    config: SimConfig,
    origin: String,
}

#[pymethods]
impl TransferStudy {
    /// The procedure's name.
    #[getter]
    fn name(&self) -> String {
        self.procedure.name.clone()
    }

    /// The arms in order: original, lesioned, transferred.
    #[getter]
    fn arms(&self) -> Vec<SimulationResult> {
        self.arms
            .iter()
            .map(|a| SimulationResult {
                model: Arc::clone(&a.model),
                origin: format!("{} ({})", self.origin, a.which),
                config: self.config.clone(),
                trial: a.trial.clone(),
            })
            .collect()
    }

    /// Writes what `manus transfer` writes (report.md, figures, each arm's results) into
    /// folder `out`; returns their paths.
    fn write(&self, py: Python<'_>, out: PathBuf) -> PyResult<Vec<PathBuf>> {
        py.detach(|| -> Result<Vec<PathBuf>, Error> {
            let files = manus::study::surgery::study_files(
                &self.procedure,
                &self.arms,
                &self.config,
                &self.origin,
            )?;
            Ok(manus::output::atomic::write_set(&out, &files)?.0)
        })
        .map_err(py_err)
    }
}

/// Simulates a tendon transfer on `model`: a built-in `preset` (`manus.transfer_presets()`),
/// or a custom one (`donor`, `recipient`, optional `cut`, `join`, `via` sites, `tension_posture`
/// {dof: degrees}, `tension_strain`, `disable` muscles). `motion`: the movement (default: the
/// procedure's). Runs the original, lesioned and transferred models without the GIL.
#[pyfunction]
#[pyo3(signature = (model, preset=None, donor=None, recipient=None, cut=None, join=None, via=None, tension_posture=None, tension_strain=0.0, disable=None, motion=None, config=None))]
#[allow(clippy::too_many_arguments)]
fn transfer(
    py: Python<'_>,
    model: &Model,
    preset: Option<String>,
    donor: Option<String>,
    recipient: Option<String>,
    cut: Option<String>,
    join: Option<String>,
    via: Option<Vec<String>>,
    tension_posture: Option<std::collections::BTreeMap<String, f64>>,
    tension_strain: f64,
    disable: Option<Vec<String>>,
    motion: Option<String>,
    config: Option<&Bound<'_, PyDict>>,
) -> PyResult<TransferStudy> {
    use manus::study::surgery;
    let config = config_from(config)?;
    let custom = match (donor, recipient) {
        (Some(donor), Some(recipient)) => Some(surgery::CustomTransfer {
            donor,
            recipient,
            cut,
            join,
            via: via.unwrap_or_default(),
            tension_posture: tension_posture.unwrap_or_default(),
            tension_strain,
            disable: disable.unwrap_or_default(),
            motion: motion
                .clone()
                .ok_or_else(|| value_error("a custom transfer needs motion="))?,
        }),
        (None, None) => None,
        _ => {
            return Err(value_error(
                "a custom transfer needs both donor= and recipient=",
            ))
        }
    };
    let procedure = surgery::choose(preset.as_deref(), custom).map_err(py_err)?;
    let spec = model.loaded.spec.clone();
    let rs = Arc::clone(model.rs());
    let motion_name = motion.unwrap_or_else(|| procedure.motion.clone());
    let (arms, procedure) = py
        .detach(|| -> Result<_, Error> {
            let models = surgery::models(&spec, &procedure)?;
            let t = motions::load(&motion_name, &rs, TableOptions::default())?;
            Ok((surgery::run(&models, &t, &config)?, procedure))
        })
        .map_err(py_err)?;
    Ok(TransferStudy {
        procedure,
        arms,
        config,
        origin: model.loaded.origin.clone(),
    })
}

/// Activations from a surface-EMG recording (.csv or .sto) with a RON channel map, resampled
/// at `rate` [Hz]: (time [s] (frames,), muscle names, activations (frames, muscles)).
#[pyfunction]
#[pyo3(signature = (recording, channel_map, rate=100.0))]
fn emg_activations<'py>(
    py: Python<'py>,
    recording: PathBuf,
    channel_map: PathBuf,
    rate: f64,
) -> PyResult<EmgResult<'py>> {
    let result = py
        .detach(|| -> Result<_, Error> {
            let file = manus::input::recording::read(&recording)?;
            let map = manus::input::recording::read_channel_map(&channel_map)?;
            Ok(manus::input::recording::activations(
                &file,
                &map,
                rate,
                "EMG-derived activations",
            )?)
        })
        .map_err(py_err)?;
    let table = result.table;
    let n = table.columns.len();
    Ok((
        table.time.into_pyarray(py),
        table.columns,
        matrix(py, table.rows.into_iter(), n),
    ))
}

/// Runs one batch job (a dict or JSON text with the fields of a `manus batch` job: name,
/// model, operations (RON text of a list, or a list of RON strings), motion, config, seed)
/// into folder `out`, unless its file `<name>.json` is already there. Returns (summary as JSON
/// text, resumed). Runs without the GIL; used by `manus.batch` on Dask workers.
#[pyfunction]
fn run_job(py: Python<'_>, job_json: &str, out: PathBuf) -> PyResult<(String, bool)> {
    let mut value: serde_json::Value =
        serde_json::from_str(job_json).map_err(|e| value_error(format!("job: {e}")))?;
    // Operations may be given as RON text (as in a job file) instead of JSON.
    if let Some(text) = value.get("operations").and_then(|v| v.as_str()) {
        let ops: Vec<manus::anatomy::surgery::Operation> =
            ron::from_str(text).map_err(|e| value_error(format!("job operations: {e}")))?;
        value["operations"] = serde_json::to_value(ops).expect("operations serialise");
    }
    let job: manus::study::job::Job =
        serde_json::from_value(value).map_err(|e| value_error(format!("job: {e}")))?;
    manus::study::job::check_names(std::slice::from_ref(&job)).map_err(py_err)?;
    let (summary, resumed) = py
        .detach(|| manus::study::batch::run_job_to(&out, &job))
        .map_err(py_err)?;
    let text = serde_json::to_string(&summary).expect("a summary serialises");
    Ok((text, resumed))
}

/// The models shipped inside manus: (name, description).
#[pyfunction]
fn builtin_models() -> Vec<(&'static str, &'static str)> {
    manus::anatomy::BUILTIN_MODELS
        .iter()
        .map(|(n, _, d)| (*n, *d))
        .collect()
}

/// The built-in movements' names.
#[pyfunction]
fn builtin_motions() -> Vec<&'static str> {
    motions::BUILTIN.iter().map(|(n, _)| *n).collect()
}

/// The built-in tendon-transfer procedures: (name, description).
#[pyfunction]
fn transfer_presets() -> Vec<(&'static str, String)> {
    manus::study::surgery::PRESETS
        .iter()
        .filter_map(|(n, _)| manus::study::surgery::preset(n).map(|p| (*n, p.description)))
        .collect()
}

#[pymodule]
fn _manus(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Model>()?;
    m.add_class::<SimulationResult>()?;
    m.add_class::<Simulator>()?;
    m.add_class::<Frame>()?;
    m.add_class::<TransferStudy>()?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(transfer, m)?)?;
    m.add_function(wrap_pyfunction!(emg_activations, m)?)?;
    m.add_function(wrap_pyfunction!(builtin_models, m)?)?;
    m.add_function(wrap_pyfunction!(builtin_motions, m)?)?;
    m.add_function(wrap_pyfunction!(transfer_presets, m)?)?;
    m.add_function(wrap_pyfunction!(run_job, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
