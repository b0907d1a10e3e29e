//! # regtrack for Python
//!
//! The extension module `regtrack._regtrack` (PyO3 + numpy), re-exported by the `regtrack`
//! package (`python/regtrack/__init__.py`). A thin layer over the core's video-front-end types,
//! with no tracking logic of its own:
//!
//! * `PointTracker(config="klt")` over `points::PointTracks` (the `klt` point tracker);
//! * `TrackerBatch(spec)` over `composite::PatchTracks` (many patches, any tracker spec);
//! * `Tracker(spec)`: one patch, `initialize(frame, corners)` / `update(frame)`;
//! * `load_gray(path)`: an image file as a `float32` array in the 8-bit scale.
//!
//! Frames are 2-D `uint8` or `float32` arrays (height, width) whose rows are contiguous (a crop
//! of a larger array is fine); they are read straight from the array's buffer into the engine's
//! plane, with no intermediate copy. The GIL is released while a frame is tracked, so Python
//! threads with their own trackers track in parallel; one tracker used from several threads
//! serialises on its lock. Errors are exceptions: `TypeError` (a wrong dtype or type),
//! `ValueError` (a wrong shape, or rows that are not contiguous), and the `RegtrackError`
//! family for what the engine rejects.
use std::sync::{Mutex, MutexGuard};

use numpy::{
    AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArrayLike2, PyArrayMethods, PyUntypedArray,
    PyUntypedArrayMethods,
};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use regtrack_core::composite::{PatchId, PatchTracks, DEFAULT_MIN_ZNCC};
use regtrack_core::points::{KltConfig, PointId, PointTracks};
use regtrack_core::{DVec2, Error, ErrorKind, Plane, Quad, TrackResult};

create_exception!(regtrack, RegtrackError, PyException, "Base class of the errors regtrack raises.");
create_exception!(
    regtrack,
    ConfigError,
    RegtrackError,
    "A configuration or tracker spec that does not parse or is out of range."
);
create_exception!(regtrack, ImageError, RegtrackError, "An unusable frame: too small, non-finite pixels, another size than the current frame, or an image file that does not decode.");
create_exception!(
    regtrack,
    InvalidArgumentError,
    RegtrackError,
    "A point off the frame, a degenerate quad or one outside the image, a negative distance."
);
create_exception!(regtrack, FileError, RegtrackError, "A file that cannot be read.");
create_exception!(regtrack, NoFrameError, RegtrackError, "The call needs a frame first (next_frame / initialize).");
create_exception!(regtrack, UnknownIdError, RegtrackError, "The id names no live point or patch of this tracker.");
create_exception!(regtrack, TexturelessError, RegtrackError, "The patch has no texture to track.");

/// The engine's error as the exception of its kind.
fn err(e: Error) -> PyErr {
    let m = e.to_string();
    match e.kind() {
        ErrorKind::Config => ConfigError::new_err(m),
        ErrorKind::Image => ImageError::new_err(m),
        ErrorKind::Argument => InvalidArgumentError::new_err(m),
        ErrorKind::NoFrame => NoFrameError::new_err(m),
        ErrorKind::UnknownId => UnknownIdError::new_err(m),
        ErrorKind::Textureless => TexturelessError::new_err(m),
        ErrorKind::File => FileError::new_err(m),
    }
}

/// Locks a tracker; a lock poisoned by a panic in an earlier call is an error.
fn lock<T>(m: &Mutex<T>) -> PyResult<MutexGuard<'_, T>> {
    m.lock().map_err(|_| RegtrackError::new_err("the tracker is unusable after an internal error in an earlier call"))
}

/// Rows of a 2-D array view, each contiguous, into a plane.
fn plane_from<T: Copy>(v: numpy::ndarray::ArrayView2<'_, T>, to_f32: impl Fn(T) -> f32) -> PyResult<Plane> {
    let (h, w) = v.dim();
    if v.strides()[1] != 1 && w > 1 {
        return Err(PyValueError::new_err(format!(
            "frame rows are not contiguous (strides {:?} elements): pass np.ascontiguousarray(frame)",
            v.strides()
        )));
    }
    let mut data = Vec::with_capacity(h * w);
    for row in v.rows() {
        let row = row.to_slice().ok_or_else(|| PyValueError::new_err("frame rows are not contiguous"))?;
        data.extend(row.iter().map(|&x| to_f32(x)));
    }
    Plane::new(w, h, data).map_err(err)
}

/// A frame argument: a 2-D uint8 or float32 array (float32 in the 8-bit scale 0..255).
fn read_frame(frame: &Bound<'_, PyAny>) -> PyResult<Plane> {
    if let Ok(a) = frame.cast::<PyArray2<u8>>() {
        return plane_from(a.readonly().as_array(), f32::from);
    }
    if let Ok(a) = frame.cast::<PyArray2<f32>>() {
        return plane_from(a.readonly().as_array(), |x| x);
    }
    match frame.cast::<PyUntypedArray>() {
        Ok(a) if a.ndim() != 2 => Err(PyValueError::new_err(format!(
            "frame has shape {:?}: expected a 2-D gray image (height, width)",
            a.shape()
        ))),
        Ok(a) => Err(PyTypeError::new_err(format!("frame dtype is {}: expected uint8 or float32 (0..255)", a.dtype()))),
        Err(_) => Err(PyTypeError::new_err(format!(
            "frame is a {}: expected a numpy array (height, width) of uint8 or float32",
            frame.get_type().name()?
        ))),
    }
}

/// An (N, 2) array of points.
fn read_points(points: &PyArrayLike2<'_, f64, AllowTypeChange>) -> PyResult<Vec<DVec2>> {
    let v = points.as_array();
    if v.ncols() != 2 {
        return Err(PyValueError::new_err(format!("points have shape {:?}: expected (N, 2)", v.shape())));
    }
    Ok(v.rows().into_iter().map(|r| DVec2::new(r[0], r[1])).collect())
}

/// A (4, 2) array of corners (UL, UR, LR, LL).
fn read_quad(corners: &PyArrayLike2<'_, f64, AllowTypeChange>) -> PyResult<Quad> {
    let v = corners.as_array();
    if v.shape() != [4, 2] {
        return Err(PyValueError::new_err(format!(
            "corners have shape {:?}: expected (4, 2), the UL, UR, LR, LL corners as x, y",
            v.shape()
        )));
    }
    Ok(Quad(std::array::from_fn(|i| DVec2::new(v[[i, 0]], v[[i, 1]]))))
}

/// Ids as a uint64 array.
fn id_array(py: Python<'_>, ids: impl Iterator<Item = u64>) -> Bound<'_, PyArray1<u64>> {
    ids.collect::<Vec<_>>().into_pyarray(py)
}

/// Flat values as an array of shape `shape`.
fn shaped<'py>(py: Python<'py>, flat: Vec<f64>, shape: &[usize]) -> PyResult<Bound<'py, PyAny>> {
    Ok(flat.into_pyarray(py).reshape(shape)?.into_any())
}

fn corners_array<'py>(py: Python<'py>, q: &Quad) -> PyResult<Bound<'py, PyAny>> {
    shaped(py, q.to_flat().to_vec(), &[4, 2])
}

/// The `klt` point tracker through a video: `next_frame(frame)` tracks every live point into
/// the frame (the first frame only becomes the current one) and drops the lost ones;
/// `add` / `detect` put points on the current frame; ids are never reused.
#[pyclass(frozen, module = "regtrack")]
struct PointTracker {
    inner: Mutex<PointTracks>,
    config: String,
}

#[pymethods]
impl PointTracker {
    /// A point tracker configured by `config`, `klt[,option...]` (window, levels, max-iters,
    /// epsilon, min-eigen, fb, min-correlation, share, par).
    #[new]
    #[pyo3(signature = (config = "klt"))]
    fn new(config: &str) -> PyResult<Self> {
        let cfg: KltConfig =
            config.parse().map_err(|e: String| ConfigError::new_err(format!("point tracker '{config}': {e}")))?;
        Ok(Self { inner: Mutex::new(PointTracks::new(cfg).map_err(err)?), config: cfg.to_string() })
    }

    /// Tracks every live point into `frame` (2-D uint8 or float32); the GIL is released meanwhile.
    fn next_frame(&self, py: Python<'_>, frame: &Bound<'_, PyAny>) -> PyResult<()> {
        let plane = read_frame(frame)?;
        py.detach(|| lock(&self.inner)?.next_frame(plane).map_err(err))
    }

    /// Adds points of the current frame, an (N, 2) array of x, y; returns their ids.
    fn add<'py>(
        &self,
        py: Python<'py>,
        points: PyArrayLike2<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyArray1<u64>>> {
        let pts = read_points(&points)?;
        let ids = py.detach(|| lock(&self.inner)?.add(&pts).map_err(err))?;
        Ok(id_array(py, ids))
    }

    /// Detects up to `max` Shi-Tomasi corners of the current frame at least `min_distance` px
    /// from each other and from the live points, adds them and returns their ids.
    #[pyo3(signature = (max, min_distance = 7.0))]
    fn detect<'py>(&self, py: Python<'py>, max: usize, min_distance: f64) -> PyResult<Bound<'py, PyArray1<u64>>> {
        let ids = py.detach(|| lock(&self.inner)?.detect(max, min_distance).map_err(err))?;
        Ok(id_array(py, ids))
    }

    /// Stops tracking the live point `id`.
    fn remove(&self, id: u64) -> PyResult<()> {
        lock(&self.inner)?.remove(PointId(id)).map_err(err)
    }

    fn __len__(&self) -> PyResult<usize> {
        Ok(lock(&self.inner)?.len())
    }

    /// The live points' ids (uint64), in the order they were added.
    #[getter]
    fn ids<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<u64>>> {
        Ok(id_array(py, lock(&self.inner)?.ids().iter().map(|i| i.0)))
    }

    /// The live points' positions in the current frame, (N, 2) float64.
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let t = lock(&self.inner)?;
        let flat = t.positions().iter().flat_map(|p| [p.x, p.y]).collect();
        shaped(py, flat, &[t.len(), 2])
    }

    /// The last update, every point it tracked (lost ones included), as a dict of arrays:
    /// `id`, `position` (N, 2), `status` (list of words: converged, max_iterations, left_image,
    /// flat, non_finite, diverged, forward_backward, low_correlation, out_of_range), `ok`
    /// (bool), `iterations`, `residual`, `correlation`, `min_eigen`, `fb_error`.
    fn results<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let t = lock(&self.inner)?;
        let (ids, rs) = t.last_results();
        let d = PyDict::new(py);
        d.set_item("id", id_array(py, ids.iter().map(|i| i.0)))?;
        d.set_item(
            "position",
            shaped(py, rs.iter().flat_map(|r| [r.position.x, r.position.y]).collect(), &[rs.len(), 2])?,
        )?;
        d.set_item("status", rs.iter().map(|r| r.status.name()).collect::<Vec<_>>())?;
        d.set_item("ok", rs.iter().map(|r| r.status.is_ok()).collect::<Vec<_>>().into_pyarray(py))?;
        d.set_item("iterations", rs.iter().map(|r| r.iterations).collect::<Vec<_>>().into_pyarray(py))?;
        for (k, f) in [
            ("residual", (|r| r.residual) as fn(&regtrack_core::points::PointResult) -> f64),
            ("correlation", |r| r.correlation),
            ("min_eigen", |r| r.min_eigen),
            ("fb_error", |r| r.fb_error),
        ] {
            d.set_item(k, rs.iter().map(f).collect::<Vec<_>>().into_pyarray(py))?;
        }
        Ok(d)
    }

    /// The configuration's canonical string.
    #[getter]
    fn config(&self) -> &str {
        &self.config
    }

    fn __repr__(&self) -> PyResult<String> {
        Ok(format!("PointTracker('{}', {} live points)", self.config, self.__len__()?))
    }
}

/// Patches through a video, all tracked by one tracker spec (`esm/ncc/homography`, `lmes`,
/// `pffc`, ...): `next_frame(frame)` tracks every patch into the frame (the first frame only
/// becomes the current one); `add(corners)` puts a patch on the current frame. A patch that
/// fails stays, with its failure status, until removed or moved.
#[pyclass(frozen, module = "regtrack")]
struct TrackerBatch {
    inner: Mutex<PatchTracks>,
    spec: String,
}

/// A patch's result as a dict: `corners` (4, 2), `status` (word), `ok`, `iterations`.
fn patch_dict<'py>(py: Python<'py>, r: &TrackResult) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("corners", corners_array(py, &r.corners)?)?;
    d.set_item("status", r.status.name())?;
    d.set_item("ok", r.status.is_ok())?;
    d.set_item("iterations", r.iterations)?;
    Ok(d)
}

fn patch_tracks(spec: &str, min_zncc: Option<f64>) -> PyResult<PatchTracks> {
    let cfg = spec.parse().map_err(|e: String| ConfigError::new_err(format!("tracker '{spec}': {e}")))?;
    PatchTracks::with_min_zncc(cfg, min_zncc).map_err(err)
}

#[pymethods]
impl TrackerBatch {
    /// A batch of the tracker `spec` (regtrack's `--tracker` grammar). `min_zncc`: the
    /// appearance check's bar (a result less like the patch's last accepted appearance fails
    /// with status `mismatch`); `None` turns the check off.
    #[new]
    #[pyo3(signature = (spec, min_zncc = Some(DEFAULT_MIN_ZNCC)))]
    fn new(spec: &str, min_zncc: Option<f64>) -> PyResult<Self> {
        let t = patch_tracks(spec, min_zncc)?;
        Ok(Self { spec: regtrack_core::Spec::from(t.config().clone()).to_string(), inner: Mutex::new(t) })
    }

    /// Tracks every patch into `frame` (2-D uint8 or float32); the GIL is released meanwhile.
    fn next_frame(&self, py: Python<'_>, frame: &Bound<'_, PyAny>) -> PyResult<()> {
        let plane = read_frame(frame)?;
        py.detach(|| lock(&self.inner)?.next_frame(plane).map_err(err))
    }

    /// Adds a patch on `corners` ((4, 2): UL, UR, LR, LL as x, y) of the current frame; returns
    /// its id.
    fn add(&self, py: Python<'_>, corners: PyArrayLike2<'_, f64, AllowTypeChange>) -> PyResult<u64> {
        let q = read_quad(&corners)?;
        py.detach(|| lock(&self.inner)?.add(&q).map(|id| id.0).map_err(err))
    }

    /// Stops tracking patch `id`.
    fn remove(&self, id: u64) -> PyResult<()> {
        lock(&self.inner)?.remove(PatchId(id)).map_err(err)
    }

    /// Moves patch `id`'s estimate to `corners` (4, 2).
    fn set_corners(&self, id: u64, corners: PyArrayLike2<'_, f64, AllowTypeChange>) -> PyResult<()> {
        let q = read_quad(&corners)?;
        lock(&self.inner)?.set_corners(PatchId(id), &q).map_err(err)
    }

    /// Patch `id`'s last result: a dict of `corners` (4, 2), `status`, `ok`, `iterations`.
    fn result<'py>(&self, py: Python<'py>, id: u64) -> PyResult<Bound<'py, PyDict>> {
        let r = lock(&self.inner)?.result(PatchId(id)).map_err(err)?;
        patch_dict(py, &r)
    }

    /// Every patch's last result, in the order they were added: a dict of `id` (N,),
    /// `corners` (N, 4, 2), `status` (list of words), `ok` (bool), `iterations`.
    fn results<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let t = lock(&self.inner)?;
        let d = PyDict::new(py);
        d.set_item("id", id_array(py, t.results().map(|(id, _)| id.0)))?;
        d.set_item(
            "corners",
            shaped(py, t.results().flat_map(|(_, r)| r.corners.to_flat()).collect(), &[t.len(), 4, 2])?,
        )?;
        d.set_item("status", t.results().map(|(_, r)| r.status.name()).collect::<Vec<_>>())?;
        d.set_item("ok", t.results().map(|(_, r)| r.status.is_ok()).collect::<Vec<_>>().into_pyarray(py))?;
        d.set_item("iterations", t.results().map(|(_, r)| r.iterations).collect::<Vec<_>>().into_pyarray(py))?;
        Ok(d)
    }

    fn __len__(&self) -> PyResult<usize> {
        Ok(lock(&self.inner)?.len())
    }

    /// The tracker's canonical spec.
    #[getter]
    fn spec(&self) -> &str {
        &self.spec
    }

    fn __repr__(&self) -> PyResult<String> {
        Ok(format!("TrackerBatch('{}', {} patches)", self.spec, self.__len__()?))
    }
}

/// One patch tracker: `initialize(frame, corners)`, then `update(frame)` for each new frame.
#[pyclass(frozen, module = "regtrack")]
struct Tracker {
    inner: Mutex<(PatchTracks, Option<PatchId>)>,
    spec: String,
}

#[pymethods]
impl Tracker {
    /// A tracker of `spec` (default ICLK + SSD + homography); `min_zncc` as `TrackerBatch`'s.
    #[new]
    #[pyo3(signature = (spec = "iclk/ssd/homography", min_zncc = Some(DEFAULT_MIN_ZNCC)))]
    fn new(spec: &str, min_zncc: Option<f64>) -> PyResult<Self> {
        let t = patch_tracks(spec, min_zncc)?;
        Ok(Self { spec: regtrack_core::Spec::from(t.config().clone()).to_string(), inner: Mutex::new((t, None)) })
    }

    /// Starts (or starts again) on the region `corners` (4, 2) of `frame`.
    fn initialize(
        &self,
        py: Python<'_>,
        frame: &Bound<'_, PyAny>,
        corners: PyArrayLike2<'_, f64, AllowTypeChange>,
    ) -> PyResult<()> {
        let (plane, q) = (read_frame(frame)?, read_quad(&corners)?);
        py.detach(|| {
            let mut g = lock(&self.inner)?;
            let (t, id) = &mut *g;
            // A fresh tracker, so that a frame of another size can start a new sequence.
            let mut fresh = PatchTracks::with_min_zncc(t.config().clone(), t.min_zncc()).map_err(err)?;
            fresh.next_frame(plane).map_err(err)?;
            let new = fresh.add(&q).map_err(err)?;
            (*t, *id) = (fresh, Some(new));
            Ok(())
        })
    }

    /// Tracks into `frame`; returns the result dict (`corners` (4, 2), `status`, `ok`,
    /// `iterations`). The GIL is released meanwhile.
    fn update<'py>(&self, py: Python<'py>, frame: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
        let plane = read_frame(frame)?;
        let r = py.detach(|| {
            let mut g = lock(&self.inner)?;
            let (t, id) = &mut *g;
            let id = id.ok_or_else(|| err(Error::NotInitialized))?;
            t.next_frame(plane).map_err(err)?;
            t.result(id).map_err(err)
        })?;
        patch_dict(py, &r)
    }

    /// The tracker's canonical spec.
    #[getter]
    fn spec(&self) -> &str {
        &self.spec
    }

    fn __repr__(&self) -> String {
        format!("Tracker('{}')", self.spec)
    }
}

/// An image file (PNG, JPEG, BMP, PNM, TIFF) as a 2-D float32 array of gray values, 0..255.
#[pyfunction]
fn load_gray<'py>(py: Python<'py>, path: std::path::PathBuf) -> PyResult<Bound<'py, PyAny>> {
    let p = py.detach(|| regtrack_core::image::load_gray(&path)).map_err(err)?;
    let (w, h) = (p.width(), p.height());
    Ok(p.data().to_vec().into_pyarray(py).reshape([h, w])?.into_any())
}

/// The SIMD backend the kernels run on (chosen at run time from the CPU: avx512, avx2, sse2 or
/// scalar; the environment variable REGTRACK_SIMD can lower it).
#[pyfunction]
fn simd_backend() -> &'static str {
    regtrack_core::simd::active_name()
}

#[pymodule]
fn _regtrack(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PointTracker>()?;
    m.add_class::<TrackerBatch>()?;
    m.add_class::<Tracker>()?;
    m.add_function(wrap_pyfunction!(load_gray, m)?)?;
    m.add_function(wrap_pyfunction!(simd_backend, m)?)?;
    let py = m.py();
    for (name, ty) in [
        ("RegtrackError", py.get_type::<RegtrackError>()),
        ("ConfigError", py.get_type::<ConfigError>()),
        ("ImageError", py.get_type::<ImageError>()),
        ("FileError", py.get_type::<FileError>()),
        ("InvalidArgumentError", py.get_type::<InvalidArgumentError>()),
        ("NoFrameError", py.get_type::<NoFrameError>()),
        ("UnknownIdError", py.get_type::<UnknownIdError>()),
        ("TexturelessError", py.get_type::<TexturelessError>()),
    ] {
        m.add(name, ty)?;
    }
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
