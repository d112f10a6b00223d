//! A small safe wrapper over the MuJoCo 2.2.2 C API: model and data ownership, error and warning handlers, the
//! version check, loading, and the few computations the validation needs.
//!
//! **Handlers.** MuJoCo's default error handler prints, appends to `./MUJOCO_LOG.TXT` and then blocks on stdin
//! ("Press Enter to exit"); the default warning handler also writes the log file. [`init`] (called by every
//! constructor here) installs handlers first: warnings are collected per thread ([`take_warnings`]); an error of
//! the engine itself (MuJoCo's `mju_error`, e.g. out of stack memory) prints the message and aborts the process,
//! because MuJoCo does not expect the handler to return and the process cannot safely continue. Bad input (a
//! missing or invalid MJCF, wrong array sizes, unknown names) never gets there: it is a [`MujocoError`].

use crate::sys;
use nalgebra::{DMatrix, Matrix3, Vector3};
use std::cell::RefCell;
use std::ffi::{CStr, CString, c_char, c_int};
use std::path::Path;
use std::ptr::NonNull;
use std::sync::{Mutex, OnceLock};

/// The MuJoCo version these bindings were generated for (`mjVERSION_HEADER`).
pub const HEADER_VERSION: i32 = sys::mjVERSION_HEADER as i32;

/// The only MuJoCo version this wrapper supports (2.2.2: struct layouts and API differ in other versions).
pub const SUPPORTED_VERSION: i32 = 222;

/// Why a MuJoCo operation failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MujocoError {
    /// The library and the header it was compiled against disagree, or are not 2.2.2.
    #[error(
        "MuJoCo version mismatch: library {library}, header {header}, supported {SUPPORTED_VERSION} \
         (install Debian's libmujoco-dev 2.2.2)"
    )]
    Version {
        /// `mj_version()`.
        library: i32,
        /// `mjVERSION_HEADER`.
        header: i32,
    },
    /// The MJCF could not be read or compiled.
    #[error("{file}: MuJoCo could not load the model: {message}")]
    Load {
        /// File (or `<string>`).
        file: String,
        /// MuJoCo's message.
        message: String,
    },
    /// A temporary file for the MJCF could not be written.
    #[error("cannot write a temporary MJCF file")]
    TempFile(#[source] std::io::Error),
    /// `mj_makeData` failed.
    #[error("MuJoCo could not allocate the data of the model")]
    Alloc,
    /// A name that the model does not have.
    #[error("the MuJoCo model has no {kind} named `{name}`")]
    UnknownName {
        /// Object kind (`body`, `site`, …).
        kind: &'static str,
        /// Requested name.
        name: String,
    },
    /// An array of the wrong size, an index out of range or a value the model cannot take.
    #[error("{0}")]
    Invalid(String),
}

thread_local! {
    static WARNINGS: RefCell<Vec<String>> = const { RefCell::new(Vec::new()) };
}

/// The text of a message MuJoCo hands its warning and error handlers.
///
/// # Safety
/// `msg` is null or a NUL-terminated string.
unsafe fn message(msg: *const c_char) -> String {
    if msg.is_null() {
        String::from("(no message)")
    } else {
        // SAFETY: NUL-terminated, by the caller's contract.
        unsafe { CStr::from_ptr(msg) }
            .to_string_lossy()
            .into_owned()
    }
}

unsafe extern "C" fn on_warning(msg: *const c_char) {
    // SAFETY: MuJoCo passes a NUL-terminated message (or none).
    let text = unsafe { message(msg) };
    WARNINGS.with(|w| w.borrow_mut().push(text));
}

unsafe extern "C" fn on_error(msg: *const c_char) {
    // SAFETY: MuJoCo passes a NUL-terminated message (or none).
    let text = unsafe { message(msg) };
    eprintln!("MuJoCo fatal error: {text}");
    std::process::abort();
}

/// Installs the error and warning handlers (once per process) and checks the library version. Every constructor
/// of this module calls it; calling it again is free.
pub fn init() -> Result<(), MujocoError> {
    static INIT: OnceLock<Result<(), (i32, i32)>> = OnceLock::new();
    let r = INIT.get_or_init(|| {
        // SAFETY: plain writes of function pointers to MuJoCo's global hooks, done once before any other call.
        unsafe {
            sys::mju_user_warning = Some(on_warning);
            sys::mju_user_error = Some(on_error);
        }
        // SAFETY: no arguments, no side effects.
        let library = unsafe { sys::mj_version() };
        if library == HEADER_VERSION && library == SUPPORTED_VERSION {
            Ok(())
        } else {
            Err((library, HEADER_VERSION))
        }
    });
    r.map_err(|(library, header)| MujocoError::Version { library, header })
}

/// Installs MuJoCo's timer callback (`mjcb_time`, microseconds on a monotonic clock), so that `d.timer` records
/// the time of each stage of `mj_step` ([`MjData::timers_us`]). Global and harmless (a few clock reads per step).
pub fn enable_timers() {
    static START: OnceLock<std::time::Instant> = OnceLock::new();
    unsafe extern "C" fn now_us() -> f64 {
        START
            .get_or_init(std::time::Instant::now)
            .elapsed()
            .as_secs_f64()
            * 1e6
    }
    START.get_or_init(std::time::Instant::now);
    // SAFETY: a plain write of a function pointer to MuJoCo's global hook; the function is thread-safe.
    unsafe { sys::mjcb_time = Some(now_us) };
}

/// Names of MuJoCo 2.2's timers, in `mjtTimer` order.
pub const TIMER_STAGES: [&str; sys::mjNTIMER as usize] = [
    "step",
    "forward",
    "inverse",
    "position",
    "velocity",
    "actuation",
    "acceleration",
    "constraint",
    "pos_kinematics",
    "pos_inertia",
    "pos_collision",
    "pos_make",
    "pos_project",
];

/// The warnings MuJoCo reported on this thread since the last call (and clears them).
pub fn take_warnings() -> Vec<String> {
    WARNINGS.with(|w| std::mem::take(&mut *w.borrow_mut()))
}

/// MuJoCo 2.2 keeps global state while parsing and compiling (e.g. the last model for `mj_saveLastXML`): one
/// load at a time.
static LOAD_LOCK: Mutex<()> = Mutex::new(());

/// Object kinds for name look-ups.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObjKind {
    /// A body.
    Body,
    /// A joint.
    Joint,
    /// A geom.
    Geom,
    /// A site.
    Site,
    /// An actuator.
    Actuator,
    /// An equality constraint.
    Equality,
}

impl ObjKind {
    fn raw(self) -> c_int {
        (match self {
            ObjKind::Body => sys::mjOBJ_BODY,
            ObjKind::Joint => sys::mjOBJ_JOINT,
            ObjKind::Geom => sys::mjOBJ_GEOM,
            ObjKind::Site => sys::mjOBJ_SITE,
            ObjKind::Actuator => sys::mjOBJ_ACTUATOR,
            ObjKind::Equality => sys::mjOBJ_EQUALITY,
        }) as c_int
    }

    fn label(self) -> &'static str {
        match self {
            ObjKind::Body => "body",
            ObjKind::Joint => "joint",
            ObjKind::Geom => "geom",
            ObjKind::Site => "site",
            ObjKind::Actuator => "actuator",
            ObjKind::Equality => "equality",
        }
    }
}

/// Joint types of MuJoCo.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointType {
    /// Free joint (7 qpos, 6 qvel).
    Free,
    /// Ball joint.
    Ball,
    /// Slide joint.
    Slide,
    /// Hinge joint.
    Hinge,
}

/// A compiled MuJoCo model (`mjModel`), freed on drop.
pub struct MjModel {
    ptr: NonNull<sys::mjModel>,
}

// SAFETY: the model is owned; MuJoCo reads it through `const mjModel*` from any thread, and mutation here needs
// `&mut self`.
unsafe impl Send for MjModel {}
// SAFETY: as above: shared access is read-only.
unsafe impl Sync for MjModel {}

impl Drop for MjModel {
    fn drop(&mut self) {
        // SAFETY: the pointer came from mj_loadXML and is freed once.
        unsafe { sys::mj_deleteModel(self.ptr.as_ptr()) }
    }
}

impl std::fmt::Debug for MjModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "MjModel {{ nq: {}, nv: {}, nu: {}, nbody: {} }}",
            self.nq(),
            self.nv(),
            self.nu(),
            self.nbody()
        )
    }
}

/// A model freshly loaded, with what the compiler said.
#[derive(Debug)]
pub struct Loaded {
    /// The model.
    pub model: MjModel,
    /// Warnings of the compiler (in `mj_loadXML`'s message buffer) and of the warning handler during the load.
    pub warnings: Vec<String>,
}

/// Accessors of a model's sizes: each reads the `int` field of `mjModel` of its name as a `usize`.
macro_rules! sizes {
    ($($(#[$doc:meta])* $name:ident;)*) => {
        $(
            $(#[$doc])*
            pub fn $name(&self) -> usize {
                self.raw().$name as usize
            }
        )*
    };
}

impl MjModel {
    /// Loads and compiles an MJCF file (MuJoCo alone: see [`MjModel::apply_exact_inertias`]).
    pub fn load_xml_file(path: &Path) -> Result<Loaded, MujocoError> {
        init()?;
        let file = path.display().to_string();
        if !path.is_file() {
            return Err(MujocoError::Load {
                file,
                message: "no such file".into(),
            });
        }
        let cpath =
            CString::new(path.as_os_str().as_encoded_bytes()).map_err(|_| MujocoError::Load {
                file: file.clone(),
                message: "path contains a NUL byte".into(),
            })?;
        let mut err = vec![0 as c_char; 1000];
        let _guard = LOAD_LOCK.lock().unwrap_or_else(|p| p.into_inner());
        take_warnings();
        // SAFETY: valid NUL-terminated path, no VFS, error buffer of the given size.
        let raw = unsafe {
            sys::mj_loadXML(
                cpath.as_ptr(),
                std::ptr::null(),
                err.as_mut_ptr(),
                err.len() as c_int,
            )
        };
        // SAFETY: MuJoCo NUL-terminates the buffer (zero-initialised, and it writes at most error_sz bytes).
        let message = unsafe { CStr::from_ptr(err.as_ptr()) }
            .to_string_lossy()
            .trim()
            .to_string();
        let mut warnings = take_warnings();
        match NonNull::new(raw) {
            None => Err(MujocoError::Load {
                file,
                message: if message.is_empty() {
                    "unknown error".into()
                } else {
                    message
                },
            }),
            Some(ptr) => {
                if !message.is_empty() {
                    warnings.insert(0, message);
                }
                Ok(Loaded {
                    model: MjModel { ptr },
                    warnings,
                })
            }
        }
    }

    /// Loads MJCF text through a temporary file (MuJoCo 2.2 has no `mj_loadXMLString`). The text must not
    /// reference other files by relative path.
    pub fn load_xml_str(xml: &str) -> Result<Loaded, MujocoError> {
        init()?;
        let mut tmp = tempfile::Builder::new()
            .prefix("gait-mjcf-")
            .suffix(".xml")
            .tempfile()
            .map_err(MujocoError::TempFile)?;
        use std::io::Write;
        tmp.write_all(xml.as_bytes())
            .and_then(|_| tmp.flush())
            .map_err(MujocoError::TempFile)?;
        Self::load_xml_file(tmp.path()).map_err(|e| match e {
            MujocoError::Load { message, .. } => MujocoError::Load {
                file: "<MJCF text>".into(),
                message,
            },
            other => other,
        })
    }

    /// The raw model (read-only).
    pub fn raw(&self) -> &sys::mjModel {
        // SAFETY: the pointer is valid for the lifetime of self.
        unsafe { self.ptr.as_ref() }
    }

    fn raw_mut(&mut self) -> &mut sys::mjModel {
        // SAFETY: the pointer is valid and uniquely borrowed through &mut self.
        unsafe { self.ptr.as_mut() }
    }

    pub(crate) fn as_ptr(&self) -> *const sys::mjModel {
        self.ptr.as_ptr()
    }

    sizes! {
        /// Number of position coordinates.
        nq;
        /// Number of degrees of freedom.
        nv;
        /// Number of actuators.
        nu;
        /// Number of bodies, the world included.
        nbody;
        /// Number of joints.
        njnt;
        /// Number of sites.
        nsite;
        /// Number of geoms.
        ngeom;
        /// The maximum number of contacts (`nconmax`).
        nconmax;
    }

    /// The integration time step (s).
    pub fn timestep(&self) -> f64 {
        self.raw().opt.timestep
    }

    /// Index of the object called `name`.
    pub fn id(&self, kind: ObjKind, name: &str) -> Result<usize, MujocoError> {
        let unknown = || MujocoError::UnknownName {
            kind: kind.label(),
            name: name.into(),
        };
        let c = CString::new(name).map_err(|_| unknown())?;
        // SAFETY: valid model and NUL-terminated name.
        let id = unsafe { sys::mj_name2id(self.as_ptr(), kind.raw(), c.as_ptr()) };
        usize::try_from(id).map_err(|_| unknown())
    }

    /// Name of object `id` (empty if unnamed or out of range).
    pub fn name(&self, kind: ObjKind, id: usize) -> String {
        let Ok(i) = c_int::try_from(id) else {
            return String::new();
        };
        // SAFETY: valid model; MuJoCo returns NULL for a bad id.
        let p = unsafe { sys::mj_id2name(self.as_ptr(), kind.raw(), i) };
        if p.is_null() {
            String::new()
        } else {
            // SAFETY: names are NUL-terminated in the model's name buffer.
            unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
        }
    }

    /// Type, `qpos` address and `qvel` address of joint `j`.
    pub fn joint(&self, j: usize) -> Result<(JointType, usize, usize), MujocoError> {
        if j >= self.njnt() {
            return Err(MujocoError::Invalid(format!(
                "joint {j} out of range (njnt {})",
                self.njnt()
            )));
        }
        let m = self.raw();
        // SAFETY: j < njnt and the arrays have njnt entries.
        let (t, qa, da) = unsafe {
            (
                *m.jnt_type.add(j) as u32,
                *m.jnt_qposadr.add(j),
                *m.jnt_dofadr.add(j),
            )
        };
        let t = match t {
            sys::mjJNT_FREE => JointType::Free,
            sys::mjJNT_BALL => JointType::Ball,
            sys::mjJNT_SLIDE => JointType::Slide,
            _ => JointType::Hinge,
        };
        Ok((t, qa as usize, da as usize))
    }

    /// Mass of body `b`.
    pub fn body_mass(&self, b: usize) -> f64 {
        self.slice(self.raw().body_mass, self.nbody(), 1)[b]
    }

    /// Total mass (`body_subtreemass` of the world).
    pub fn total_mass(&self) -> f64 {
        self.slice(self.raw().body_subtreemass, self.nbody(), 1)[0]
    }

    /// The model's `qpos0`.
    pub fn qpos0(&self) -> &[f64] {
        self.slice(self.raw().qpos0, self.nq(), 1)
    }

    /// The values of the custom numeric field `name`.
    pub fn numeric(&self, name: &str) -> Option<&[f64]> {
        let m = self.raw();
        let i = self.numeric_id(name)?;
        let adr = self.slice(m.numeric_adr, m.nnumeric as usize, 1)[i] as usize;
        let size = self.slice(m.numeric_size, m.nnumeric as usize, 1)[i] as usize;
        self.slice(m.numeric_data, m.nnumericdata as usize, 1)
            .get(adr..adr + size)
    }

    fn numeric_id(&self, name: &str) -> Option<usize> {
        let c = CString::new(name).ok()?;
        // SAFETY: valid model and NUL-terminated name.
        let id = unsafe { sys::mj_name2id(self.as_ptr(), sys::mjOBJ_NUMERIC as c_int, c.as_ptr()) };
        usize::try_from(id).ok()
    }

    /// Names of all custom numeric fields.
    pub fn numeric_names(&self) -> Vec<String> {
        (0..self.raw().nnumeric as usize)
            .map(|i| {
                // SAFETY: valid model; i < nnumeric.
                let p = unsafe {
                    sys::mj_id2name(self.as_ptr(), sys::mjOBJ_NUMERIC as c_int, i as c_int)
                };
                if p.is_null() {
                    String::new()
                } else {
                    // SAFETY: NUL-terminated name.
                    unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
                }
            })
            .collect()
    }

    /// Writes the exact inertias carried by `gaitopt_inertia:BODY` numeric fields (see `gait-mjcf`) into the
    /// compiled model — `body_mass`, `body_ipos`, `body_iquat`, `body_inertia` — then recomputes
    /// `body_subtreemass` and MuJoCo's constants derived from the inertias (`mj_setConst`). Returns the bodies
    /// patched. The MJCF writes the same `ipos`/`iquat` in the placeholder, so the compiler's frame flags
    /// (`body_sameframe`, `body_simple`) stay right; this is checked.
    pub fn apply_exact_inertias(&mut self) -> Result<Vec<String>, MujocoError> {
        let prefix = gait_mjcf::INERTIA_NUMERIC_PREFIX;
        let mut patched = Vec::new();
        for name in self.numeric_names() {
            let Some(body) = name.strip_prefix(prefix) else {
                continue;
            };
            let vals: Vec<f64> = self.numeric(&name).unwrap_or(&[]).to_vec();
            if vals.len() != gait_mjcf::INERTIA_NUMERIC_SIZE || vals.iter().any(|v| !v.is_finite())
            {
                return Err(MujocoError::Invalid(format!(
                    "numeric `{name}`: want {} finite values, got {vals:?}",
                    gait_mjcf::INERTIA_NUMERIC_SIZE
                )));
            }
            let b = self.id(ObjKind::Body, body)?;
            let m = self.raw_mut();
            // SAFETY: b < nbody and each array has nbody × its width entries.
            unsafe {
                let ipos = std::slice::from_raw_parts_mut(m.body_ipos.add(3 * b), 3);
                let iquat = std::slice::from_raw_parts_mut(m.body_iquat.add(4 * b), 4);
                let same = ipos
                    .iter()
                    .zip(&vals[1..4])
                    .all(|(a, v)| (a - v).abs() <= 1e-12)
                    && (iquat
                        .iter()
                        .zip(&vals[4..8])
                        .all(|(a, v)| (a - v).abs() <= 1e-12)
                        || iquat
                            .iter()
                            .zip(&vals[4..8])
                            .all(|(a, v)| (a + v).abs() <= 1e-12));
                if !same {
                    return Err(MujocoError::Invalid(format!(
                        "numeric `{name}`: the body's compiled inertial frame (ipos {ipos:?}, iquat {iquat:?}) \
                         is not the one of the exact values; regenerate the MJCF"
                    )));
                }
                *m.body_mass.add(b) = vals[0];
                ipos.copy_from_slice(&vals[1..4]);
                iquat.copy_from_slice(&vals[4..8]);
                std::slice::from_raw_parts_mut(m.body_inertia.add(3 * b), 3)
                    .copy_from_slice(&vals[8..11]);
            }
            patched.push(body.to_string());
        }
        if !patched.is_empty() {
            self.refresh_derived_inertias()?;
        }
        Ok(patched)
    }

    /// Scales every body's mass and rotational inertia by `factor` (the model-error disturbance of `gait walk`:
    /// the simulated body heavier or lighter than the plan's), then recomputes `body_subtreemass` and MuJoCo's
    /// constants derived from the inertias (`mj_setConst`).
    pub fn scale_inertias(&mut self, factor: f64) -> Result<(), MujocoError> {
        if !(factor > 0.0 && factor.is_finite()) {
            return Err(MujocoError::Invalid(format!(
                "mass scale {factor}: must be positive"
            )));
        }
        let nb = self.nbody();
        let m = self.raw_mut();
        // SAFETY: each array has nbody × its width entries.
        unsafe {
            let mass = std::slice::from_raw_parts_mut(m.body_mass, nb);
            let inertia = std::slice::from_raw_parts_mut(m.body_inertia, 3 * nb);
            for x in mass.iter_mut() {
                *x *= factor;
            }
            for x in inertia.iter_mut() {
                *x *= factor;
            }
        }
        self.refresh_derived_inertias()
    }

    /// After body masses or inertias change: recomputes `body_subtreemass` and MuJoCo's constants derived from
    /// the inertias (`mj_setConst`, on a scratch data made for the model and freed right after).
    fn refresh_derived_inertias(&mut self) -> Result<(), MujocoError> {
        let nb = self.nbody();
        let m = self.raw_mut();
        // SAFETY: each array has nbody entries.
        unsafe {
            let mass = std::slice::from_raw_parts(m.body_mass, nb);
            let parent = std::slice::from_raw_parts(m.body_parentid, nb);
            let sub = std::slice::from_raw_parts_mut(m.body_subtreemass, nb);
            sub.copy_from_slice(mass);
            for i in (1..nb).rev() {
                let p = parent[i] as usize;
                sub[p] += sub[i];
            }
        }
        // SAFETY: valid model; the data is a scratch made for it and freed right after.
        unsafe {
            let d = sys::mj_makeData(self.as_ptr());
            if d.is_null() {
                return Err(MujocoError::Alloc);
            }
            sys::mj_setConst(self.ptr.as_ptr(), d);
            sys::mj_deleteData(d);
        }
        Ok(())
    }

    /// Control range `(lo, hi)` of actuator `a` (`(-inf, inf)` if it is not `ctrllimited`).
    pub fn ctrl_range(&self, a: usize) -> (f64, f64) {
        let nu = self.nu();
        if a >= nu {
            return (f64::NEG_INFINITY, f64::INFINITY);
        }
        let limited = self.slice(self.raw().actuator_ctrllimited, nu, 1)[a] != 0;
        if !limited {
            return (f64::NEG_INFINITY, f64::INFINITY);
        }
        let r = self.slice(self.raw().actuator_ctrlrange, nu, 2);
        (r[2 * a], r[2 * a + 1])
    }

    /// Body of site `s`.
    pub fn site_body(&self, s: usize) -> Result<usize, MujocoError> {
        let ns = self.nsite();
        if s >= ns {
            return Err(MujocoError::Invalid(format!(
                "site {s} out of range (nsite {ns})"
            )));
        }
        Ok(self.slice(self.raw().site_bodyid, ns, 1)[s] as usize)
    }

    /// Body of geom `g`.
    pub fn geom_body(&self, g: usize) -> Result<usize, MujocoError> {
        let ng = self.ngeom();
        if g >= ng {
            return Err(MujocoError::Invalid(format!(
                "geom {g} out of range (ngeom {ng})"
            )));
        }
        Ok(self.slice(self.raw().geom_bodyid, ng, 1)[g] as usize)
    }

    /// Size parameters of geom `g` (`geom_size`: the radius first for a sphere).
    pub fn geom_size(&self, g: usize) -> Result<[f64; 3], MujocoError> {
        let ng = self.ngeom();
        if g >= ng {
            return Err(MujocoError::Invalid(format!(
                "geom {g} out of range (ngeom {ng})"
            )));
        }
        let a = self.slice(self.raw().geom_size, ng, 3);
        Ok([a[3 * g], a[3 * g + 1], a[3 * g + 2]])
    }

    /// A copy of the model (`mj_copyModel`) with another integration time step: to step one [`MjData`] with
    /// several time steps ([`MjData::step1_with`], [`MjData::step2_with`]).
    pub fn copy_with_timestep(&self, h: f64) -> Result<MjModel, MujocoError> {
        // SAFETY: a valid model; a NULL destination makes MuJoCo allocate the copy.
        let raw = unsafe { sys::mj_copyModel(std::ptr::null_mut(), self.as_ptr()) };
        let mut m = NonNull::new(raw)
            .map(|ptr| MjModel { ptr })
            .ok_or(MujocoError::Alloc)?;
        m.set_timestep(h)?;
        Ok(m)
    }

    /// Whether `mjData` made for `other` fits this model (same sizes of every array and buffer), as for a copy.
    pub fn same_layout(&self, other: &MjModel) -> bool {
        let (a, b) = (self.raw(), other.raw());
        (
            a.nq, a.nv, a.nu, a.na, a.nbody, a.njnt, a.ngeom, a.nsite, a.neq,
        ) == (
            b.nq, b.nv, b.nu, b.na, b.nbody, b.njnt, b.ngeom, b.nsite, b.neq,
        ) && (a.nconmax, a.njmax, a.nstack, a.nuserdata, a.nbuffer)
            == (b.nconmax, b.njmax, b.nstack, b.nuserdata, b.nbuffer)
    }

    /// Sets the integration time step (s; finite and positive).
    pub fn set_timestep(&mut self, h: f64) -> Result<(), MujocoError> {
        if !(h.is_finite() && h > 0.0) {
            return Err(MujocoError::Invalid(format!(
                "time step {h}: must be finite and positive"
            )));
        }
        self.raw_mut().opt.timestep = h;
        Ok(())
    }

    /// Sets the armature (rotor inertia added to the mass matrix's diagonal, kg·m²) and the viscous damping
    /// (N·m·s/rad) of degree of freedom `dof`. These change the simulated body: declare any use.
    pub fn set_dof_armature_damping(
        &mut self,
        dof: usize,
        armature: f64,
        damping: f64,
    ) -> Result<(), MujocoError> {
        let nv = self.nv();
        if dof >= nv || !(armature >= 0.0 && damping >= 0.0) {
            return Err(MujocoError::Invalid(format!(
                "dof {dof} (nv {nv}), armature {armature}, damping {damping}: out of range"
            )));
        }
        let m = self.raw_mut();
        // SAFETY: dof < nv and both arrays have nv entries.
        unsafe {
            *m.dof_armature.add(dof) = armature;
            *m.dof_damping.add(dof) = damping;
        }
        Ok(())
    }

    /// Enables or disables the joint-limit constraints (`mjDSBL_LIMIT` of `opt.disableflags`).
    pub fn set_limits_enabled(&mut self, enabled: bool) {
        self.set_enabled(sys::mjDSBL_LIMIT as c_int, enabled);
    }

    /// Number of equality constraints.
    pub fn neq(&self) -> usize {
        self.raw().neq as usize
    }

    /// The numeric data of equality constraint `e` (`eq_data`, `mjNEQDATA` values; for a `connect`: the anchor
    /// in body1's frame, then the same point in body2's frame — world coordinates when body2 is the world).
    pub fn eq_data(&self, e: usize) -> Result<&[f64], MujocoError> {
        let (n, w) = (self.neq(), sys::mjNEQDATA as usize);
        if e >= n {
            return Err(MujocoError::Invalid(format!(
                "equality {e} out of range (neq {n})"
            )));
        }
        Ok(&self.slice(self.raw().eq_data, n, w)[w * e..w * (e + 1)])
    }

    /// Activates or deactivates equality constraint `e` and, if given, replaces the start of its data
    /// (`eq_data`), through a shared reference: the data of a replay borrows its model, and these are the only
    /// values a replay changes as it goes.
    ///
    /// # Safety
    ///
    /// No other reference to the model's `eq_active` or `eq_data` entries may be in use, and no simulation with
    /// this model may run concurrently (on another thread) while this call writes them.
    pub unsafe fn set_equality(
        &self,
        e: usize,
        active: bool,
        data: Option<&[f64]>,
    ) -> Result<(), MujocoError> {
        let (n, w) = (self.neq(), sys::mjNEQDATA as usize);
        if e >= n || data.is_some_and(|d| d.len() > w) {
            return Err(MujocoError::Invalid(format!(
                "equality {e} (neq {n}) or data longer than {w}"
            )));
        }
        let m = self.raw();
        // SAFETY: e < neq, the arrays have neq (× mjNEQDATA) entries, and the caller guarantees exclusive use.
        unsafe {
            *m.eq_active.add(e) = u8::from(active);
            if let Some(d) = data {
                for (i, x) in d.iter().enumerate() {
                    *m.eq_data.add(w * e + i) = *x;
                }
            }
        }
        Ok(())
    }

    /// Viscous damping of dof `dof` (`dof_damping`, N·m·s/rad).
    pub fn dof_damping(&self, dof: usize) -> Result<f64, MujocoError> {
        let nv = self.nv();
        if dof >= nv {
            return Err(MujocoError::Invalid(format!("dof {dof} (nv {nv})")));
        }
        // SAFETY: dof < nv and the array has nv entries.
        Ok(unsafe { *self.raw().dof_damping.add(dof) })
    }

    /// Sets the viscous damping of dof `dof` through a shared reference, as [`MjModel::set_equality`] does: a
    /// replay integrates the diagonal velocity gains of its feedback law as joint damping, which MuJoCo's Euler
    /// and implicit integrators treat implicitly.
    ///
    /// # Safety
    ///
    /// No other reference to the model's `dof_damping` entries may be in use, and no simulation with this model
    /// may run concurrently (on another thread) while this call writes them.
    pub unsafe fn set_dof_damping_shared(
        &self,
        dof: usize,
        damping: f64,
    ) -> Result<(), MujocoError> {
        let nv = self.nv();
        if dof >= nv || !(damping >= 0.0 && damping.is_finite()) {
            return Err(MujocoError::Invalid(format!(
                "dof {dof} (nv {nv}), damping {damping}: out of range"
            )));
        }
        let m = self.raw();
        // SAFETY: dof < nv, the array has nv entries, and the caller guarantees exclusive use.
        unsafe { *m.dof_damping.add(dof) = damping };
        Ok(())
    }

    /// Whether MuJoCo clamps each actuator's `ctrl` to its `ctrlrange` (`mjDSBL_CLAMPCTRL` not set).
    pub fn ctrl_clamping(&self) -> bool {
        self.raw().opt.disableflags & (sys::mjDSBL_CLAMPCTRL as c_int) == 0
    }

    /// Switches MuJoCo's clamping of `ctrl` through a shared reference, as [`MjModel::set_dof_damping_shared`]
    /// does the damping: a replay with implicit gains clamps the law's torque itself and then adds the damping's
    /// compensation, which MuJoCo must not clamp again.
    ///
    /// # Safety
    ///
    /// No other reference to the model's `opt.disableflags` may be in use, and no simulation with this model may
    /// run concurrently (on another thread) while this call writes it.
    pub unsafe fn set_ctrl_clamping_shared(&self, on: bool) {
        // SAFETY: the pointer is valid for the lifetime of self, and the caller guarantees exclusive use.
        let flags = unsafe { &mut *std::ptr::addr_of_mut!((*self.ptr.as_ptr()).opt.disableflags) };
        set_disabled(flags, sys::mjDSBL_CLAMPCTRL as c_int, on);
    }

    /// Whether contact constraints are enabled (`mjDSBL_CONTACT` not set).
    pub fn contacts_enabled(&self) -> bool {
        self.raw().opt.disableflags & (sys::mjDSBL_CONTACT as c_int) == 0
    }

    /// Enables or disables every contact constraint (`mjDSBL_CONTACT` of `opt.disableflags`).
    pub fn set_contacts_enabled(&mut self, enabled: bool) {
        self.set_enabled(sys::mjDSBL_CONTACT as c_int, enabled);
    }

    /// Clears (`enabled`) or sets the `mjDSBL_*` bit `flag` of `opt.disableflags`.
    fn set_enabled(&mut self, flag: c_int, enabled: bool) {
        set_disabled(&mut self.raw_mut().opt.disableflags, flag, enabled);
    }

    /// Whether the integrator is `RK4` (which `mj_step1`/`mj_step2` do not support: `mj_step2` integrates
    /// with Euler).
    pub fn integrator_is_rk4(&self) -> bool {
        self.raw().opt.integrator == sys::mjINT_RK4 as c_int
    }

    fn slice<T>(&self, p: *const T, n: usize, width: usize) -> &[T] {
        if p.is_null() || n == 0 {
            return &[];
        }
        // SAFETY: MuJoCo arrays of n × width entries, alive as long as the model.
        unsafe { std::slice::from_raw_parts(p, n * width) }
    }
}

mod data;
pub use data::{Contact, MjData, WARNING_KINDS, WarningCount};

/// Clears `flag` in MuJoCo's `disableflags` when `enabled`, else sets it.
fn set_disabled(flags: &mut c_int, flag: c_int, enabled: bool) {
    if enabled {
        *flags &= !flag;
    } else {
        *flags |= flag;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const BALL: &str = r#"<mujoco><worldbody><geom type="plane" size="0 0 1"/>
<body name="ball" pos="0 0 1"><freejoint/><geom type="sphere" size="0.1" mass="1"/>
<site name="top" pos="0 0 0.1"/></body></worldbody></mujoco>"#;

    #[test]
    fn version_is_checked_and_handlers_installed() {
        init().unwrap();
        // SAFETY: reading the hooks installed by init.
        let (e, w) = unsafe { (sys::mju_user_error, sys::mju_user_warning) };
        assert!(e.is_some() && w.is_some());
        assert_eq!(HEADER_VERSION, SUPPORTED_VERSION);
    }

    #[test]
    fn loads_steps_and_counts_warnings_without_blocking() {
        let loaded = MjModel::load_xml_str(BALL).unwrap();
        assert!(loaded.warnings.is_empty(), "{:?}", loaded.warnings);
        let m = loaded.model;
        assert_eq!((m.nq(), m.nv(), m.nbody()), (7, 6, 2));
        let mut d = MjData::new(&m).unwrap();
        for _ in 0..600 {
            d.step();
        }
        d.forward();
        // The ball rests on the plane: one contact carrying its weight.
        let c = d.contacts();
        assert_eq!(c.len(), 1);
        assert!((c[0].force.z.abs() - 9.81).abs() < 0.1, "{c:?}");
        let top = d.site_xpos(m.id(ObjKind::Site, "top").unwrap()).unwrap();
        assert!((top.z - 0.2).abs() < 0.01, "{top}");
        assert!(d.active_warnings().is_empty());
        // A NaN position: MuJoCo warns (through our handler, no log file, no prompt) and counts it.
        take_warnings();
        d.qpos_mut()[0] = f64::NAN;
        d.step();
        let w = d.active_warnings();
        assert_eq!(w.len(), 1, "{w:?}");
        assert_eq!(w[0].kind, "BADQPOS");
        assert!(!take_warnings().is_empty());
        assert!(d.set_state(&[0.0; 3], &[0.0; 6]).is_err());
        assert!(m.id(ObjKind::Body, "nope").is_err());
        assert!(d.subtree_com(5).is_err());
    }

    #[test]
    fn bad_mjcf_is_an_error() {
        let e = MjModel::load_xml_str(
            "<mujoco><worldbody><body><joint type=\"bogus\"/></body></worldbody></mujoco>",
        )
        .unwrap_err();
        assert!(matches!(e, MujocoError::Load { .. }), "{e}");
    }
}
