//! Import of the MuJoCo XML (MJCF) subset that MyoSuite models use, into an [`AnatomySpec`].
//!
//! Read: `<include>` (paths relative to the main file's folder, then the including file's),
//! `<default>` classes (`class`, `childclass`, nested inheritance), `<compiler angle eulerseq
//! balanceinertia boundmass boundinertia inertiafromgeom inertiagrouprange>`, bodies with `pos`
//! and `quat`/`euler`/`axisangle`/`xyaxes`/`zaxis`, `<inertial>` (`mass`, `pos`, `diaginertia`
//! or `fullinertia`, orientation), hinge joints (`axis`, `pos`, `range`, `ref`, `damping`,
//! `armature`), sites, sphere and cylinder geoms used by tendons (with `fromto` for cylinders),
//! `<spatial>` tendons (`site`, `geom` with `sidesite`) and `<muscle>`/`<general>` actuators on
//! tendons.
//!
//! Mass properties follow MuJoCo's compiler: a body without `<inertial>` (or every body, with
//! `inertiafromgeom="true"`) gets the sum of its geoms' (sphere, capsule, cylinder, ellipsoid,
//! box; a geom's `mass`, else `density` (1000) x volume; MuJoCo's formulas, the capsule as a
//! cylinder and two hemispheres), principal moments bounded by `boundinertia` and balanced by
//! `balanceinertia`; every body, a massless one too, gets at least `boundmass` (a massless one
//! then `boundinertia` on each axis, its centre of mass where MuJoCo 4.0.1 puts it: at the
//! body's `pos` vector in its own frame). Mesh geoms count as MuJoCo counts them: the `<mesh>`
//! asset's STL file (found in `meshdir`, else `assetdir`, else beside the main file), after its
//! `refpos`, `refquat` and `scale`, measured by its `inertia` variant (`legacy`, MuJoCo 4.0.1's
//! default, `exact`, `shell` or `convex`; `crate::mesh`); equal to MuJoCo's body masses, centres
//! and inertias on fixtures/mjcf/meshes. A mesh whose file is missing or not an STL file is left
//! out with a warning naming the geom and the file. Imported MyoArm's inverse dynamics equals
//! MuJoCo's `mj_inverse` to 1e-15 (crates/manus-kinematics/tests/myoarm_reference.rs; the
//! mesh-free copy).
//!
//! A MuJoCo muscle has no tendon slack length or optimal fibre length of its own: it normalises
//! length as `range[0] + (L - lengthrange[0]) / L0` with `L0 = (lengthrange[1] -
//! lengthrange[0]) / (range[1] - range[0])`. The import keeps that normalisation exactly:
//! `optimal_fiber_length = L0` and `tendon_slack_length = lengthrange[0] - range[0] L0`, so that
//! the strain `(L - lts)/l0 - 1` of manus equals MuJoCo's normalised length minus 1. Where that
//! implies a slack length below 1 mm (MuJoCo has no physical tendon, and some MyoArm muscles
//! come out negative), the muscle gets a 1 mm tendon and the l0 that matches MuJoCo's
//! normalised length at the middle of its length range, with a warning.
//! `f_max` is `force` (`<muscle>`) or `gainprm[2]` (`<general>`). Walter's `ia` is not in MJCF:
//! imported muscles get `ia = 1`, and a warning says so.
//!
//! What is not modelled (mesh and other geom shapes, contacts, equality constraints, visual
//! settings, actuators on joints, tendons without an actuator) is listed in the returned
//! warnings, never silently dropped. Errors name the element and its file and line.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

use nalgebra::{
    Isometry3, Matrix3, Point3, Quaternion, Translation3, Unit, UnitQuaternion, Vector3,
};

use crate::spec::{
    AnatomySpec, BodySpec, Inertial, JointSpec, MuscleSpec, PathElement, Shape, SiteSpec,
    SurfaceSpec,
};

mod inertia;

/// Choices of what part of an MJCF model to import.
#[derive(Debug, Clone, Default)]
pub struct MjcfOptions {
    /// Import only the subtree of this body, which becomes the fixed root, placed at its world
    /// pose with the joints above it at their lock or neutral values. `None`: the whole world.
    pub root: Option<String>,
    /// Joints to lock at a value [rad]: they become fixed transforms.
    pub lock: Vec<(String, f64)>,
    /// If set, every other joint is locked at its neutral value (0 clipped into its range),
    /// the posture MuJoCo's `qpos = 0` gives.
    pub keep_joints: Option<Vec<String>>,
}

/// The imported spec, and what the import could not carry over.
#[derive(Debug, Clone)]
pub struct MjcfImport {
    pub spec: AnatomySpec,
    pub warnings: Vec<String>,
}

/// An MJCF file that cannot be imported.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MjcfError {
    #[error("cannot read MJCF file {}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: XML error: {message}", path.display())]
    Xml { path: PathBuf, message: String },
    #[error("{}:{line}: <{element}>: {message}", path.display())]
    Element {
        path: PathBuf,
        line: u32,
        element: String,
        message: String,
    },
    #[error("{what} `{name}` named in the import options is not in the MJCF model")]
    UnknownOption { what: &'static str, name: String },
}

/// Imports the MJCF file at `path`.
pub fn import_file(path: &Path, options: &MjcfOptions) -> Result<MjcfImport, MjcfError> {
    let mut files = Vec::new();
    let main_dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
    let root = load_element_tree(path, &main_dir, &mut files, 0)?;
    if root.tag != "mujoco" {
        return Err(element_error(
            &files,
            &root,
            "the root element must be <mujoco>",
        ));
    }
    Importer::new(files, options).run(&root)
}

// ---------------------------------------------------------------------------------------------
// An owned element tree with includes spliced in.

#[derive(Debug)]
struct El {
    tag: String,
    attrs: Vec<(String, String)>,
    children: Vec<El>,
    file: usize,
    line: u32,
}

impl El {
    fn get(&self, key: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    fn children<'a>(&'a self, tag: &'a str) -> impl Iterator<Item = &'a El> + 'a {
        self.children.iter().filter(move |c| c.tag == tag)
    }
}

fn element_error(files: &[PathBuf], el: &El, message: impl Into<String>) -> MjcfError {
    MjcfError::Element {
        path: files[el.file].clone(),
        line: el.line,
        element: el.tag.clone(),
        message: message.into(),
    }
}

const MAX_INCLUDE_DEPTH: usize = 16;

/// Shortest tendon slack length an imported muscle gets [m] (see `Importer::actuator`).
const MIN_TENDON_SLACK: f64 = 1e-3;

fn load_element_tree(
    path: &Path,
    main_dir: &Path,
    files: &mut Vec<PathBuf>,
    depth: usize,
) -> Result<El, MjcfError> {
    let text = std::fs::read_to_string(path).map_err(|source| MjcfError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let text = text.trim_start_matches('\u{feff}');
    let doc = roxmltree::Document::parse(text).map_err(|e| MjcfError::Xml {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let file = files.len();
    files.push(path.to_path_buf());
    let here = path.parent().unwrap_or(Path::new(".")).to_path_buf();
    convert(
        &doc,
        doc.root_element(),
        file,
        main_dir,
        &here,
        files,
        depth,
    )
}

fn convert(
    doc: &roxmltree::Document<'_>,
    node: roxmltree::Node<'_, '_>,
    file: usize,
    main_dir: &Path,
    here: &Path,
    files: &mut Vec<PathBuf>,
    depth: usize,
) -> Result<El, MjcfError> {
    let line = doc.text_pos_at(node.range().start).row;
    let mut el = El {
        tag: node.tag_name().name().to_string(),
        attrs: node
            .attributes()
            .map(|a| (a.name().to_string(), a.value().to_string()))
            .collect(),
        children: Vec::new(),
        file,
        line,
    };
    for child in node.children().filter(|c| c.is_element()) {
        if child.tag_name().name() == "include" {
            let line = doc.text_pos_at(child.range().start).row;
            let err = |message: String| MjcfError::Element {
                path: files[file].clone(),
                line,
                element: "include".into(),
                message,
            };
            let Some(name) = child.attribute("file") else {
                return Err(err("missing attribute `file`".into()));
            };
            if depth >= MAX_INCLUDE_DEPTH {
                return Err(err(format!(
                    "includes nest deeper than {MAX_INCLUDE_DEPTH} levels (a cycle?)"
                )));
            }
            let candidates = [main_dir.join(name), here.join(name)];
            let Some(found) = candidates.iter().find(|p| p.is_file()) else {
                return Err(err(format!(
                    "included file `{name}` not found (looked in {} and {})",
                    main_dir.display(),
                    here.display()
                )));
            };
            let included = load_element_tree(found, main_dir, files, depth + 1)?;
            el.children.extend(included.children);
        } else {
            el.children
                .push(convert(doc, child, file, main_dir, here, files, depth)?);
        }
    }
    Ok(el)
}

// ---------------------------------------------------------------------------------------------
// Defaults.

/// Attributes of one element, in document order.
type Attrs = Vec<(String, String)>;

/// One default class: its parent class and its attributes per element tag.
type DefaultClass = (Option<String>, HashMap<String, Attrs>);

#[derive(Debug, Default)]
struct Defaults {
    /// class name -> class
    classes: HashMap<String, DefaultClass>,
}

impl Defaults {
    fn read(&mut self, el: &El, parent: Option<&str>) {
        let name = el
            .get("class")
            .unwrap_or(if parent.is_none() { "main" } else { "" })
            .to_string();
        let mut tags = HashMap::new();
        for child in &el.children {
            if child.tag == "default" {
                continue;
            }
            tags.insert(child.tag.clone(), child.attrs.clone());
        }
        self.classes
            .insert(name.clone(), (parent.map(str::to_string), tags));
        for child in el.children("default") {
            self.read(child, Some(&name));
        }
    }

    /// The default of `key` for elements `tag` of `class`, following class inheritance.
    fn lookup(&self, class: &str, tag: &str, key: &str) -> Option<&str> {
        let mut c = Some(class);
        let mut guard = 0;
        while let Some(name) = c {
            let (parent, tags) = self.classes.get(name)?;
            if let Some(v) = tags.get(tag).and_then(|a| a.iter().find(|(k, _)| k == key)) {
                return Some(v.1.as_str());
            }
            c = parent.as_deref();
            guard += 1;
            if guard > 64 {
                return None;
            }
        }
        None
    }
}

// ---------------------------------------------------------------------------------------------
// The import proper.

#[derive(Debug, Clone, Copy)]
struct Compiler {
    degrees: bool,
    eulerseq: [u8; 3],
    balance_inertia: bool,
    bound_mass: f64,
    bound_inertia: f64,
    /// `inertiafromgeom`: None for auto (the default: bodies without <inertial>), or true/false.
    inertia_from_geom: Option<bool>,
    /// `inertiagrouprange`: the geom groups that count for inertia (default 0..5).
    inertia_groups: [i64; 2],
}

/// The largest mesh file read (ASCII STL of MuJoCo's 200,000-triangle limit is about 50 MB).
const MAX_MESH_FILE_BYTES: u64 = 64 << 20;

/// A `<mesh>` asset: its file (as written) and MuJoCo's transformations of its vertices.
#[derive(Debug, Clone)]
struct MeshAsset {
    file: String,
    scale: Vector3<f64>,
    refpos: Vector3<f64>,
    refquat: UnitQuaternion<f64>,
    inertia: crate::mesh::MeshInertia,
}

struct Importer<'o> {
    files: Vec<PathBuf>,
    options: &'o MjcfOptions,
    defaults: Defaults,
    compiler: Compiler,
    /// `<compiler meshdir>` and `assetdir`, as written.
    meshdir: Option<String>,
    assetdir: Option<String>,
    meshes: HashMap<String, MeshAsset>,
    /// Each mesh's mass properties per unit density once read, or why it could not be.
    mesh_properties: HashMap<String, Result<crate::mesh::MeshProperties, String>>,
    warnings: Vec<String>,
    ignored: HashMap<String, Vec<String>>,
    bodies: Vec<BodySpec>,
    joints: Vec<JointSpec>,
    sites: Vec<SiteSpec>,
    /// Sphere and cylinder geoms in the imported subtree; only those tendons use are kept.
    candidate_surfaces: Vec<SurfaceSpec>,
    lock: HashMap<String, f64>,
    keep: Option<HashSet<String>>,
    seen_joints: HashSet<String>,
    root_found: bool,
    unnamed: usize,
}

/// Element with its resolved class, for attribute lookup.
struct Resolved<'a> {
    el: &'a El,
    class: String,
}

impl<'o> Importer<'o> {
    fn new(files: Vec<PathBuf>, options: &'o MjcfOptions) -> Self {
        Importer {
            files,
            options,
            defaults: Defaults::default(),
            compiler: Compiler {
                degrees: true,
                eulerseq: *b"xyz",
                balance_inertia: false,
                bound_mass: 0.0,
                bound_inertia: 0.0,
                inertia_from_geom: None,
                inertia_groups: [0, 5],
            },
            meshdir: None,
            assetdir: None,
            meshes: HashMap::new(),
            mesh_properties: HashMap::new(),
            warnings: Vec::new(),
            ignored: HashMap::new(),
            bodies: Vec::new(),
            joints: Vec::new(),
            sites: Vec::new(),
            candidate_surfaces: Vec::new(),
            lock: options.lock.iter().cloned().collect(),
            keep: options
                .keep_joints
                .as_ref()
                .map(|k| k.iter().cloned().collect()),
            seen_joints: HashSet::new(),
            root_found: options.root.is_none(),
            unnamed: 0,
        }
    }

    fn err(&self, el: &El, message: impl Into<String>) -> MjcfError {
        element_error(&self.files, el, message)
    }

    fn ignore(&mut self, what: &str, name: String) {
        self.ignored.entry(what.to_string()).or_default().push(name);
    }

    fn attr<'a>(&'a self, r: &'a Resolved<'_>, key: &str) -> Option<&'a str> {
        r.el.get(key)
            .or_else(|| self.defaults.lookup(&r.class, &r.el.tag, key))
    }

    /// The numbers of an attribute; each must be finite (a NaN or an infinity in a model
    /// file is a mistake to report here, before it reaches a range or a mass).
    fn numbers(&self, el: &El, key: &str, text: &str) -> Result<Vec<f64>, MjcfError> {
        text.split_whitespace()
            .map(|t| match t.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                Ok(_) => Err(self.err(
                    el,
                    format!("attribute `{key}`: `{t}` is not a finite number"),
                )),
                Err(_) => Err(self.err(el, format!("attribute `{key}`: `{t}` is not a number"))),
            })
            .collect()
    }

    fn fixed<const N: usize>(&self, el: &El, key: &str, text: &str) -> Result<[f64; N], MjcfError> {
        let v = self.numbers(el, key, text)?;
        v.as_slice().try_into().map_err(|_| {
            self.err(
                el,
                format!("attribute `{key}` needs {N} numbers, found {}", v.len()),
            )
        })
    }

    fn opt_fixed<const N: usize>(
        &self,
        r: &Resolved<'_>,
        key: &str,
    ) -> Result<Option<[f64; N]>, MjcfError> {
        self.attr(r, key)
            .map(|t| self.fixed::<N>(r.el, key, t))
            .transpose()
    }

    fn angle(&self, v: f64) -> f64 {
        if self.compiler.degrees {
            v.to_radians()
        } else {
            v
        }
    }

    fn name(&mut self, el: &El, prefix: &str) -> String {
        match el.get("name") {
            Some(n) => n.to_string(),
            None => {
                self.unnamed += 1;
                format!("{prefix}#{}", self.unnamed)
            }
        }
    }

    fn run(mut self, root: &El) -> Result<MjcfImport, MjcfError> {
        let model_name = root.get("model").unwrap_or("mjcf").to_string();
        for el in root.children("compiler") {
            self.read_compiler(el)?;
        }
        for el in root.children("default") {
            self.defaults.read(el, None);
        }
        if !self.defaults.classes.contains_key("main") {
            self.defaults
                .classes
                .insert("main".into(), (None, HashMap::new()));
        }
        for el in root.children("asset") {
            self.read_assets(el)?;
        }
        for el in &root.children {
            match el.tag.as_str() {
                "compiler" | "default" | "worldbody" | "tendon" | "actuator" | "asset" => {}
                other => self.ignore(&format!("<{other}> section"), other.to_string()),
            }
        }
        let world = root
            .children("worldbody")
            .next()
            .ok_or_else(|| self.err(root, "no <worldbody>"))?;
        let in_subtree = self.options.root.is_none();
        let root_name = self.options.root.clone().unwrap_or_else(|| "world".into());
        if in_subtree {
            self.bodies.push(BodySpec {
                name: "world".into(),
                parent: None,
                pos: [0.0; 3],
                quat: [1.0, 0.0, 0.0, 0.0],
                inertial: None,
            });
        }
        self.contents(world, "world", "main", Isometry3::identity(), in_subtree)?;
        for child in world.children("body") {
            let id = Isometry3::identity();
            self.body(child, "world", "main", id, id, in_subtree)?;
        }
        if !self.root_found {
            return Err(MjcfError::UnknownOption {
                what: "root body",
                name: root_name,
            });
        }
        for name in self.lock.keys().chain(self.keep.iter().flatten()) {
            if !self.seen_joints.contains(name) {
                return Err(MjcfError::UnknownOption {
                    what: "joint",
                    name: name.clone(),
                });
            }
        }

        // Tendons, then actuators on them.
        let mut tendons: HashMap<String, (Vec<PathElement>, bool)> = HashMap::new();
        let site_names: HashSet<String> = self.sites.iter().map(|s| s.name.clone()).collect();
        let surface_names: HashSet<String> = self
            .candidate_surfaces
            .iter()
            .map(|s| s.name.clone())
            .collect();
        for section in root.children("tendon") {
            for t in &section.children {
                let name = self.name(t, "tendon");
                if t.tag != "spatial" {
                    self.ignore(&format!("<{}> tendon", t.tag), name);
                    continue;
                }
                match self.spatial_path(t, &site_names, &surface_names)? {
                    Ok(path) => {
                        tendons.insert(name, (path, false));
                    }
                    Err(why) => self
                        .warnings
                        .push(format!("tendon `{name}` not imported: {why}")),
                }
            }
        }
        let mut muscles = Vec::new();
        let mut used_surfaces = HashSet::new();
        for section in root.children("actuator") {
            for a in &section.children {
                let name = self.name(a, "actuator");
                if let Some(m) = self.actuator(a, &name, &mut tendons, &model_name)? {
                    for e in &m.path {
                        if let PathElement::Wrap { surface, .. } = e {
                            used_surfaces.insert(surface.clone());
                        }
                    }
                    muscles.push(m);
                }
            }
        }
        let mut unused: Vec<&String> = tendons
            .iter()
            .filter(|(_, (_, used))| !used)
            .map(|(n, _)| n)
            .collect();
        unused.sort();
        if !unused.is_empty() {
            self.warnings.push(format!(
                "{} tendon(s) without a muscle actuator not imported: {}",
                unused.len(),
                list(unused.iter().map(|s| s.as_str()))
            ));
        }
        if !muscles.is_empty() {
            self.warnings.push(format!(
                "{} muscle(s) imported with ia = 1: Walter's force-length constant is not in MJCF",
                muscles.len()
            ));
        }
        let mut ignored: Vec<_> = self.ignored.drain().collect();
        ignored.sort();
        for (what, names) in ignored {
            self.warnings.push(format!(
                "not modelled: {} {what} ({})",
                names.len(),
                list(names.iter().map(String::as_str))
            ));
        }
        let surfaces: Vec<SurfaceSpec> = self
            .candidate_surfaces
            .into_iter()
            .filter(|s| used_surfaces.contains(&s.name))
            .collect();

        let description = format!(
            "Imported from MJCF {} (root `{}`, {} joints locked).",
            self.files[0].display(),
            root_name,
            self.seen_joints.len() - self.joints.len(),
        );
        Ok(MjcfImport {
            spec: AnatomySpec {
                operations: Vec::new(),
                name: model_name,
                description,
                bodies: self.bodies,
                joints: self.joints,
                coupled_joints: Vec::new(),
                passive_bands: Vec::new(),
                sites: self.sites,
                surfaces,
                muscles,
            },
            warnings: self.warnings,
        })
    }

    /// The `<mesh>` assets (their mass properties are computed when a geom uses them); other
    /// assets (textures, materials, hfields) are not needed.
    fn read_assets(&mut self, el: &El) -> Result<(), MjcfError> {
        for m in el.children("mesh") {
            let r = Resolved {
                el: m,
                class: m.get("class").unwrap_or("main").to_string(),
            };
            let Some(file) = self.attr(&r, "file").map(str::to_string) else {
                // A mesh given by its vertices in the XML, or made by a plugin.
                let name = m.get("name").unwrap_or("(unnamed)");
                self.warnings.push(format!(
                    "mesh `{name}` has no file (vertices in the XML or a plugin are not read); geoms using it are left out of the mass"
                ));
                continue;
            };
            // MuJoCo names an unnamed mesh after its file, without folder and extension.
            let name = m.get("name").map(str::to_string).unwrap_or_else(|| {
                Path::new(&file)
                    .file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_default()
            });
            let scale = self.opt_fixed::<3>(&r, "scale")?.unwrap_or([1.0; 3]);
            if scale.iter().any(|&x| x <= 0.0) {
                return Err(self.err(
                    m,
                    format!("mesh `{name}` has scale {scale:?}: a mirrored or flattened mesh (a scale <= 0) is not supported"),
                ));
            }
            let refpos = self.opt_fixed::<3>(&r, "refpos")?.unwrap_or([0.0; 3]);
            let refquat = self
                .opt_fixed::<4>(&r, "refquat")?
                .unwrap_or([1.0, 0.0, 0.0, 0.0]);
            if refquat.iter().all(|&x| x == 0.0) {
                return Err(self.err(m, format!("mesh `{name}` has refquat 0 0 0 0, no rotation")));
            }
            let inertia = match self.attr(&r, "inertia") {
                None => crate::mesh::MeshInertia::Legacy,
                Some(v) => crate::mesh::MeshInertia::parse(v).ok_or_else(|| {
                    self.err(
                        m,
                        format!(
                            "mesh `{name}`: inertia=\"{v}\": use legacy, exact, shell or convex"
                        ),
                    )
                })?,
            };
            self.meshes.insert(
                name,
                MeshAsset {
                    file,
                    scale: Vector3::from(scale),
                    refpos: Vector3::from(refpos),
                    refquat: UnitQuaternion::from_quaternion(Quaternion::new(
                        refquat[0], refquat[1], refquat[2], refquat[3],
                    )),
                    inertia,
                },
            );
        }
        Ok(())
    }

    /// Where MuJoCo looks for a mesh file: as written if absolute, else in `meshdir` (or
    /// `assetdir`), itself relative to the main file's folder unless absolute.
    fn mesh_path(&self, file: &str) -> PathBuf {
        let file = Path::new(file);
        if file.is_absolute() {
            return file.to_path_buf();
        }
        let main_dir = self
            .files
            .first()
            .and_then(|f| f.parent())
            .unwrap_or(Path::new("."));
        match self.meshdir.as_ref().or(self.assetdir.as_ref()) {
            Some(d) => main_dir.join(d).join(file),
            None => main_dir.join(file),
        }
    }

    /// Mesh `name`'s mass properties per unit density (computed once), or why there are none.
    fn mesh(&mut self, name: &str) -> Result<crate::mesh::MeshProperties, String> {
        if let Some(p) = self.mesh_properties.get(name) {
            return p.clone();
        }
        let result = match self.meshes.get(name) {
            None => Err(format!("no <mesh> asset is named `{name}`")),
            Some(asset) => {
                let path = self.mesh_path(&asset.file);
                let is_stl = path
                    .extension()
                    .is_some_and(|e| e.eq_ignore_ascii_case("stl"));
                if !is_stl {
                    Err(format!(
                        "its file {} is not an STL file (manus reads STL meshes only)",
                        path.display()
                    ))
                } else {
                    // A regular file of a size a mesh can have (MuJoCo takes at most 200,000
                    // triangles: 10 MB of binary STL), not a device or a pipe that never ends.
                    let read = match std::fs::metadata(&path) {
                        Ok(m) if !m.is_file() => Err(std::io::Error::other("not a regular file")),
                        Ok(m) if m.len() > MAX_MESH_FILE_BYTES => Err(std::io::Error::other(
                            format!("{} bytes, more than a mesh file has", m.len()),
                        )),
                        Ok(_) => std::fs::read(&path),
                        Err(e) => Err(e),
                    };
                    match read {
                        Err(e) => Err(format!("its file {} cannot be read ({e})", path.display())),
                        Ok(bytes) => crate::mesh::read_stl(&bytes)
                            .and_then(|mut mesh| {
                                mesh.transform(asset.refpos, asset.refquat, asset.scale);
                                mesh.properties(asset.inertia)
                            })
                            .map_err(|e| format!("its file {}: {e}", path.display())),
                    }
                }
            }
        };
        self.mesh_properties
            .insert(name.to_string(), result.clone());
        result
    }

    fn read_compiler(&mut self, el: &El) -> Result<(), MjcfError> {
        if let Some(a) = el.get("angle") {
            self.compiler.degrees = match a {
                "degree" => true,
                "radian" => false,
                other => {
                    return Err(self.err(el, format!("angle=\"{other}\": use degree or radian")))
                }
            };
        }
        if let Some(s) = el.get("eulerseq") {
            let b = s.as_bytes();
            if b.len() != 3 || !b.iter().all(|c| b"xyzXYZ".contains(c)) {
                return Err(self.err(
                    el,
                    format!("eulerseq=\"{s}\" must be three of x, y, z, X, Y, Z"),
                ));
            }
            self.compiler.eulerseq = [b[0], b[1], b[2]];
        }
        if let Some(d) = el.get("meshdir") {
            self.meshdir = Some(d.to_string());
        }
        if let Some(d) = el.get("assetdir") {
            self.assetdir = Some(d.to_string());
        }
        if let Some(b) = el.get("balanceinertia") {
            self.compiler.balance_inertia = b == "true";
        }
        if let Some(v) = el.get("boundmass") {
            self.compiler.bound_mass = self.fixed::<1>(el, "boundmass", v)?[0];
        }
        if let Some(v) = el.get("boundinertia") {
            self.compiler.bound_inertia = self.fixed::<1>(el, "boundinertia", v)?[0];
        }
        if let Some(v) = el.get("inertiafromgeom") {
            if !["auto", "true", "false"].contains(&v) {
                return Err(self.err(
                    el,
                    format!("inertiafromgeom=\"{v}\": use auto, true or false"),
                ));
            }
            self.compiler.inertia_from_geom = match v {
                "true" => Some(true),
                "false" => Some(false),
                _ => None,
            };
        }
        if let Some(v) = el.get("inertiagrouprange") {
            let [a, b] = self.fixed::<2>(el, "inertiagrouprange", v)?;
            self.compiler.inertia_groups = [a as i64, b as i64];
        }
        Ok(())
    }

    /// Orientation from quat / euler / axisangle / xyaxes / zaxis (at most one).
    fn orientation(&self, r: &Resolved<'_>) -> Result<UnitQuaternion<f64>, MjcfError> {
        let el = r.el;
        if let Some(q) = self.opt_fixed::<4>(r, "quat")? {
            let q = Quaternion::new(q[0], q[1], q[2], q[3]);
            if q.norm() < 1e-12 {
                return Err(self.err(el, "quat has zero norm"));
            }
            return Ok(UnitQuaternion::from_quaternion(q));
        }
        if let Some(e) = self.opt_fixed::<3>(r, "euler")? {
            let mut q = UnitQuaternion::identity();
            for (i, &c) in self.compiler.eulerseq.iter().enumerate() {
                let axis = match c.to_ascii_lowercase() {
                    b'x' => Vector3::x_axis(),
                    b'y' => Vector3::y_axis(),
                    _ => Vector3::z_axis(),
                };
                let turn = UnitQuaternion::from_axis_angle(&axis, self.angle(e[i]));
                // Lower case: axes that turn with the frame (intrinsic); upper case: fixed axes.
                q = if c.is_ascii_lowercase() {
                    q * turn
                } else {
                    turn * q
                };
            }
            return Ok(q);
        }
        if let Some(a) = self.opt_fixed::<4>(r, "axisangle")? {
            let axis = Unit::try_new(Vector3::new(a[0], a[1], a[2]), 1e-12)
                .ok_or_else(|| self.err(el, "axisangle has a zero axis"))?;
            return Ok(UnitQuaternion::from_axis_angle(&axis, self.angle(a[3])));
        }
        if let Some(a) = self.opt_fixed::<6>(r, "xyaxes")? {
            let x = Vector3::new(a[0], a[1], a[2]);
            let y = Vector3::new(a[3], a[4], a[5]);
            let x = x
                .try_normalize(1e-12)
                .ok_or_else(|| self.err(el, "xyaxes: zero x axis"))?;
            let y = (y - x * x.dot(&y))
                .try_normalize(1e-12)
                .ok_or_else(|| self.err(el, "xyaxes: y is parallel to x"))?;
            let m = Matrix3::from_columns(&[x, y, x.cross(&y)]);
            return Ok(UnitQuaternion::from_matrix(&m));
        }
        if let Some(z) = self.opt_fixed::<3>(r, "zaxis")? {
            let z = Vector3::new(z[0], z[1], z[2])
                .try_normalize(1e-12)
                .ok_or_else(|| self.err(el, "zaxis has zero length"))?;
            // The minimal rotation taking z to the given axis, as MuJoCo does.
            return Ok(
                UnitQuaternion::rotation_between(&Vector3::z(), &z).unwrap_or_else(|| {
                    UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
                }),
            );
        }
        Ok(UnitQuaternion::identity())
    }

    fn pose(&self, r: &Resolved<'_>) -> Result<Isometry3<f64>, MjcfError> {
        let pos = self.opt_fixed::<3>(r, "pos")?.unwrap_or([0.0; 3]);
        Ok(Isometry3::from_parts(
            Translation3::new(pos[0], pos[1], pos[2]),
            self.orientation(r)?,
        ))
    }

    /// Imports body `el` and its subtree. `parent_world` is the parent's content frame in the
    /// world at the neutral posture; `parent_fixed` is the transform from the parent's exported
    /// frame to its content frame (the parent's locked joints).
    fn body(
        &mut self,
        el: &El,
        parent: &str,
        parent_class: &str,
        parent_world: Isometry3<f64>,
        parent_fixed: Isometry3<f64>,
        parent_in_subtree: bool,
    ) -> Result<(), MjcfError> {
        let name = self.name(el, "body");
        // Elements inside this body default to its childclass, else the inherited one.
        let class = el.get("childclass").unwrap_or(parent_class).to_string();
        let local = self.pose(&Resolved {
            el,
            class: class.clone(),
        })?;
        let is_root = self.options.root.as_deref() == Some(name.as_str());
        if is_root {
            self.root_found = true;
        }
        let in_subtree = parent_in_subtree || is_root;

        // Joints: free ones stay joints (conjugated by the fixed transforms of locked joints
        // before them); locked ones fold into `fixed`, which is applied to the contents.
        let mut fixed = Isometry3::identity();
        let mut own_joints = Vec::new();
        for j in el
            .children
            .iter()
            .filter(|c| c.tag == "joint" || c.tag == "freejoint")
        {
            let r = Resolved {
                el: j,
                class: j.get("class").unwrap_or(&class).to_string(),
            };
            let jname = self.name(j, "joint");
            let kind = if j.tag == "freejoint" {
                "free"
            } else {
                self.attr(&r, "type").unwrap_or("hinge")
            };
            if kind != "hinge" {
                return Err(self.err(
                    j,
                    format!("joint `{jname}` is of type {kind}; only hinge joints are supported"),
                ));
            }
            let axis = self.opt_fixed::<3>(&r, "axis")?.unwrap_or([0.0, 0.0, 1.0]);
            let pos = self.opt_fixed::<3>(&r, "pos")?.unwrap_or([0.0; 3]);
            let range = self
                .opt_fixed::<2>(&r, "range")?
                .map(|[a, b]| [self.angle(a), self.angle(b)]);
            let reference = self
                .opt_fixed::<1>(&r, "ref")?
                .map(|[v]| self.angle(v))
                .unwrap_or(0.0);
            let damping = self.opt_fixed::<1>(&r, "damping")?.map(|[v]| v);
            let armature = self
                .opt_fixed::<1>(&r, "armature")?
                .map(|[v]| v)
                .filter(|v| *v != 0.0);
            let axis_v = Vector3::new(axis[0], axis[1], axis[2]);
            let axis_u = Unit::try_new(axis_v, 1e-12)
                .ok_or_else(|| self.err(j, format!("joint `{jname}` has a zero axis")))?;
            // MuJoCo treats a joint without a range (or limited="false") as unlimited.
            let limited = self.attr(&r, "limited").unwrap_or("auto") != "false" && range.is_some();
            let range = if limited {
                range.unwrap_or([-std::f64::consts::PI, std::f64::consts::PI])
            } else {
                [-std::f64::consts::PI, std::f64::consts::PI]
            };
            if range[0] > range[1] {
                return Err(self.err(
                    j,
                    format!(
                        "joint `{jname}`: range {} .. {} has its minimum above its maximum",
                        range[0], range[1]
                    ),
                ));
            }
            self.seen_joints.insert(jname.clone());
            let neutral = 0.0f64.clamp(range[0], range[1]);
            let locked_at = match self.lock.get(&jname) {
                Some(&v) => Some(v),
                // Joints above or of the fixed root do not move: neutral.
                None if !in_subtree || is_root => Some(neutral),
                None => self
                    .keep
                    .as_ref()
                    .filter(|keep| !keep.contains(&jname))
                    .map(|_| neutral),
            };
            // The joint as seen after the fixed transforms of locked joints before it.
            let anchor = fixed * Point3::new(pos[0], pos[1], pos[2]);
            let axis_w = fixed.rotation * axis_u;
            match locked_at {
                Some(value) => {
                    let turn = UnitQuaternion::from_axis_angle(&axis_w, value - reference);
                    // Rotation about the axis through the anchor.
                    let about = Isometry3::from_parts(
                        Translation3::from(anchor.coords - turn * anchor.coords),
                        turn,
                    );
                    fixed = about * fixed;
                }
                None => own_joints.push(JointSpec {
                    name: jname,
                    body: name.clone(),
                    axis: axis_w.into_inner().into(),
                    pos: anchor.coords.into(),
                    range,
                    damping,
                    armature,
                    reference: (reference != 0.0).then_some(reference),
                    // MuJoCo joint springs (`stiffness`) are not imported; MyoSuite has none.
                    passive: None,
                    function: None,
                    // A limited joint's range is kept; its ends are not made stops (MuJoCo's
                    // limit constraint is soft, with its own impedance): a model says where
                    // it has stops (`JointSpec::stop`).
                    stop: None,
                    settle: None,
                }),
            }
        }
        // World pose of the contents at the neutral posture (used to place a root body).
        let world = parent_world * local;

        if in_subtree {
            let (pos, quat) = if is_root {
                // The new root carries its world pose, with its joints folded in at neutral.
                let w = world * fixed;
                (w.translation.vector, w.rotation)
            } else {
                let exported = parent_fixed * local;
                (exported.translation.vector, exported.rotation)
            };
            let inertial = self.body_inertial(el, &name, &class, &local, &fixed)?;
            self.bodies.push(BodySpec {
                name: name.clone(),
                parent: if is_root {
                    None
                } else {
                    Some(parent.to_string())
                },
                pos: pos.into(),
                quat: quat_array(&quat),
                inertial,
            });
            if is_root && el.children.iter().any(|c| c.tag == "joint") {
                self.warnings.push(format!(
                    "root body `{name}` is fixed: its joints are locked at their neutral values"
                ));
            }
            self.joints.extend(own_joints);
            // Contents are expressed in the content frame: through `fixed`.
            self.contents(el, &name, &class, fixed, true)?;
        }
        for child in el.children("body") {
            self.body(child, &name, &class, world * fixed, fixed, in_subtree)?;
        }
        Ok(())
    }

    /// Sites and candidate wrap surfaces of a body (or the world), through `fixed`.
    fn contents(
        &mut self,
        el: &El,
        body: &str,
        class: &str,
        fixed: Isometry3<f64>,
        in_subtree: bool,
    ) -> Result<(), MjcfError> {
        for c in &el.children {
            let r = Resolved {
                el: c,
                class: c.get("class").unwrap_or(class).to_string(),
            };
            match c.tag.as_str() {
                "site" => {
                    let name = self.name(c, "site");
                    if in_subtree {
                        let p = self.opt_fixed::<3>(&r, "pos")?.unwrap_or([0.0; 3]);
                        let p = fixed * Point3::new(p[0], p[1], p[2]);
                        self.sites.push(SiteSpec {
                            name,
                            body: body.to_string(),
                            pos: p.coords.into(),
                            moves: None,
                        });
                    }
                }
                "geom" => {
                    let name = self.name(c, "geom");
                    let kind = self.attr(&r, "type").unwrap_or("sphere").to_string();
                    if !in_subtree {
                        continue;
                    }
                    if kind != "sphere" && kind != "cylinder" {
                        // Their mass counts (`geom_inertial`); their shape is not a wrap surface.
                        self.ignore(
                            &format!("{kind} geom(s) as shapes (collision, visual)"),
                            name,
                        );
                        continue;
                    }
                    let (pose, size) = self.geom_pose_size(&r, c)?;
                    let half_length = size.get(1).copied();
                    let Some(&radius) = size.first() else {
                        return Err(self.err(c, format!("geom `{name}` has no size")));
                    };
                    let shape = if kind == "sphere" {
                        Shape::Sphere { radius }
                    } else {
                        let Some(half_length) = half_length else {
                            return Err(self.err(c, format!("cylinder `{name}` needs a half length (size=\"r h\" or fromto)")));
                        };
                        Shape::Cylinder {
                            radius,
                            half_length,
                        }
                    };
                    let pose = fixed * pose;
                    self.candidate_surfaces.push(SurfaceSpec {
                        name,
                        body: body.to_string(),
                        pos: pose.translation.vector.into(),
                        quat: quat_array(&pose.rotation),
                        shape,
                    });
                }
                "body" | "joint" | "freejoint" | "inertial" => {}
                other => {
                    let name = self.name(c, other);
                    if in_subtree {
                        self.ignore(&format!("<{other}> element(s)"), name);
                    }
                }
            }
        }
        Ok(())
    }

    /// A geom's pose in its body and its `size`; with `fromto`, the segment's midpoint and
    /// direction (along z) and its half length as the second size.
    fn geom_pose_size(
        &self,
        r: &Resolved<'_>,
        g: &El,
    ) -> Result<(Isometry3<f64>, Vec<f64>), MjcfError> {
        let mut size = self
            .attr(r, "size")
            .map(|t| self.numbers(g, "size", t))
            .transpose()?
            .unwrap_or_default();
        let mut pose = self.pose(r)?;
        if let Some(ft) = self.opt_fixed::<6>(r, "fromto")? {
            let a = Vector3::new(ft[0], ft[1], ft[2]);
            let b = Vector3::new(ft[3], ft[4], ft[5]);
            let rot = UnitQuaternion::rotation_between(&Vector3::z(), &(b - a))
                .unwrap_or_else(UnitQuaternion::identity);
            pose = Isometry3::from_parts(Translation3::from((a + b) * 0.5), rot);
            size.resize(2, 0.0);
            size[1] = (b - a).norm() * 0.5;
        }
        Ok((pose, size))
    }

    /// The path of a spatial tendon, or why it cannot be imported.
    fn spatial_path(
        &self,
        t: &El,
        sites: &HashSet<String>,
        surfaces: &HashSet<String>,
    ) -> Result<Result<Vec<PathElement>, String>, MjcfError> {
        let mut path = Vec::new();
        for e in &t.children {
            match e.tag.as_str() {
                "site" => {
                    let s = e.get("site").ok_or_else(|| self.err(e, "needs `site`"))?;
                    if !sites.contains(s) {
                        return Ok(Err(format!("site `{s}` is outside the imported bodies")));
                    }
                    path.push(PathElement::Site(s.to_string()));
                }
                "geom" => {
                    let g = e.get("geom").ok_or_else(|| self.err(e, "needs `geom`"))?;
                    if !surfaces.contains(g) {
                        return Ok(Err(format!(
                            "geom `{g}` is not a sphere or cylinder of the imported bodies"
                        )));
                    }
                    let side = e.get("sidesite").map(str::to_string);
                    if let Some(s) = &side {
                        if !sites.contains(s) {
                            return Ok(Err(format!(
                                "side site `{s}` is outside the imported bodies"
                            )));
                        }
                    }
                    path.push(PathElement::Wrap {
                        surface: g.to_string(),
                        side,
                    });
                }
                "pulley" => return Ok(Err("<pulley> branches are not supported".into())),
                other => return Ok(Err(format!("<{other}> in a spatial tendon"))),
            }
        }
        Ok(Ok(path))
    }

    fn actuator(
        &mut self,
        a: &El,
        name: &str,
        tendons: &mut HashMap<String, (Vec<PathElement>, bool)>,
        model: &str,
    ) -> Result<Option<MuscleSpec>, MjcfError> {
        let r = Resolved {
            el: a,
            class: a.get("class").unwrap_or("main").to_string(),
        };
        let is_muscle = a.tag == "muscle"
            || (a.tag == "general" && self.attr(&r, "gaintype") == Some("muscle"));
        if !is_muscle {
            self.ignore(
                &format!("<{}> actuator(s) that are not muscles", a.tag),
                name.into(),
            );
            return Ok(None);
        }
        let Some(tendon) = self.attr(&r, "tendon").map(str::to_string) else {
            self.ignore("muscle actuator(s) not on a tendon", name.into());
            return Ok(None);
        };
        let Some((path, used)) = tendons.get_mut(&tendon) else {
            self.warnings.push(format!(
                "muscle `{name}` not imported: its tendon `{tendon}` was not imported"
            ));
            return Ok(None);
        };
        *used = true;
        let path = path.clone();
        let (f_max, range, from) = if a.tag == "muscle" {
            let force = self
                .opt_fixed::<1>(&r, "force")?
                .map(|[f]| f)
                .unwrap_or(-1.0);
            let range = self.opt_fixed::<2>(&r, "range")?.unwrap_or([0.75, 1.05]);
            (force, range, "force")
        } else {
            let g = self
                .attr(&r, "gainprm")
                .map(|t| self.numbers(a, "gainprm", t))
                .transpose()?
                .unwrap_or_default();
            if g.len() < 3 {
                return Err(self.err(
                    a,
                    format!("muscle `{name}`: gainprm needs at least 3 numbers"),
                ));
            }
            (g[2], [g[0], g[1]], "gainprm[2]")
        };
        if f_max <= 0.0 {
            self.warnings.push(format!(
                "muscle `{name}` not imported: its force is not given ({from} = {f_max}; MuJoCo would scale it from the model's inertia)"
            ));
            return Ok(None);
        }
        let Some([lr0, lr1]) = self.opt_fixed::<2>(&r, "lengthrange")? else {
            self.warnings.push(format!(
                "muscle `{name}` not imported: no lengthrange, so its optimal length is unknown"
            ));
            return Ok(None);
        };
        if range[1] <= range[0] || lr1 <= lr0 {
            return Err(self.err(
                a,
                format!("muscle `{name}`: range and lengthrange must be increasing"),
            ));
        }
        let mut l0 = (lr1 - lr0) / (range[1] - range[0]);
        let mut lts = lr0 - range[0] * l0;
        if lts < MIN_TENDON_SLACK {
            // MuJoCo's normalisation has no physical tendon and can imply a negative slack
            // length. Keep a 1 mm tendon and match MuJoCo's normalised length at the middle of
            // the length range instead.
            let mid_length = 0.5 * (lr0 + lr1);
            let mid_norm = 0.5 * (range[0] + range[1]);
            lts = MIN_TENDON_SLACK;
            l0 = (mid_length - lts) / mid_norm;
            self.warnings.push(format!(
                "muscle `{name}`: MuJoCo's length normalisation implies a tendon slack length of {:.4} m; \
                 imported with {MIN_TENDON_SLACK} m and l0 = {l0:.4} m, matching MuJoCo's normalised length at mid-range",
                lr0 - range[0] * (lr1 - lr0) / (range[1] - range[0])
            ));
        }
        Ok(Some(MuscleSpec {
            name: name.to_string(),
            f_max,
            optimal_fiber_length: l0,
            tendon_slack_length: lts,
            pennation: 0.0,
            ia: 1.0,
            path,
            slips: Vec::new(),
            path_wraps: Vec::new(),
            source: format!(
                "MJCF `{model}`, tendon `{tendon}`: f_max = {from}; l0 = (lengthrange[1]-lengthrange[0])/(range[1]-range[0]), lts = lengthrange[0]-range[0]*l0 (MuJoCo's length normalisation)"
            ),
        }))
    }
}

fn quat_array(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

/// The first few names of a list, for a warning.
fn list<'a>(names: impl Iterator<Item = &'a str>) -> String {
    let names: Vec<&str> = names.collect();
    let shown = names.iter().take(6).copied().collect::<Vec<_>>().join(", ");
    if names.len() > 6 {
        format!("{shown}, ... {} more", names.len() - 6)
    } else {
        shown
    }
}
