//! Boundaries in scenario files: `[[walls]]` entries besides the `[base]` and `[lid]`
//! shorthands, and what they become in the engine ([`dem_core::AnyWall`] with a
//! [`dem_contact::WallLaw`]).
//!
//! ```toml
//! [[walls]]
//! name = "side"              # used in outputs and errors; not "base" or "lid"
//! kind = "cylinder"          # "plane" | "cylinder" | "mesh" | a registered kind
//! center = [20.0, 20.0, 0.0] # cylinder: a point of the (vertical) axis, d
//! radius = 22.57             # cylinder: radius, d (particles inside)
//! # plane: point = [x, y, z] and inward normal = [nx, ny, nz]
//! # mesh:  file = "base.stl" (relative to the scenario), scale = 1.0, offset = [0, 0, 0]
//! # a kind registered by another crate (registry::ScenarioBoundary): its geometry in
//! #        parameters = { ... } (or a [walls.parameters] table after the entry)
//! motion = { kind = "sinusoidal", amplitude = 0.3, frequency = 2.2576 }  # default fixed
//! law = "particle"           # or "smooth": frictionless spring-dashpot (kn, restitution)
//! mu = 0.3                   # overrides as [base] takes them: kn, restitution, damping,
//!                            # gamma_n, kappa, mu, young, poisson
//! ```

use crate::motion_spec::MotionSpec;
use crate::scenario::ScenarioError;
use dem_core::{TriangleMesh, Vec3, WallMotion, WallShape};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The shape of a `[[walls]]` entry: written as its name, `kind = "cylinder"`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum WallKind {
    /// A plane through `point` with inward `normal`.
    Plane,
    /// A vertical cylinder about `center` of `radius`, particles inside.
    Cylinder,
    /// A triangle mesh read from the STL `file`.
    Mesh,
    /// A kind registered by another crate ([`crate::registry::ScenarioBoundary`]), its
    /// geometry in the entry's `parameters`. Any other name parses to this; loading the
    /// scenario refuses one no registry knows, with the closest name.
    Registered(String),
}

/// The built-in kinds' names.
pub const BUILTIN_KINDS: [&str; 3] = ["plane", "cylinder", "mesh"];

impl WallKind {
    /// The kind as a scenario writes it.
    pub fn name(&self) -> &str {
        match self {
            WallKind::Plane => "plane",
            WallKind::Cylinder => "cylinder",
            WallKind::Mesh => "mesh",
            WallKind::Registered(kind) => kind,
        }
    }
}

impl Serialize for WallKind {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for WallKind {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        Ok(match String::deserialize(deserializer)?.as_str() {
            "plane" => WallKind::Plane,
            "cylinder" => WallKind::Cylinder,
            "mesh" => WallKind::Mesh,
            other => WallKind::Registered(other.to_string()),
        })
    }
}

/// The contact law of a `[[walls]]` entry.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WallLawKind {
    /// The particles' law with the entry's overrides (as `[base]`).
    #[default]
    Particle,
    /// A frictionless linear spring–dashpot (`kn`, default `contact.kn`; `restitution`,
    /// default 1: elastic).
    Smooth,
}

/// One `[[walls]]` entry (module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallSpec {
    /// Name in outputs and errors.
    pub name: String,
    /// Shape.
    pub kind: WallKind,
    /// Plane: a point of it (d).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub point: Option<[f64; 3]>,
    /// Plane: normal into the particles' side (normalised).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub normal: Option<[f64; 3]>,
    /// Cylinder: a point of the axis (d).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub center: Option<[f64; 3]>,
    /// Cylinder: radius (d).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius: Option<f64>,
    /// Mesh: STL file (binary or ASCII), relative to the scenario file's folder.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub file: Option<String>,
    /// Mesh: scale of the file's coordinates into d (default 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scale: Option<f64>,
    /// Mesh: offset added after scaling (d; default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offset: Option<[f64; 3]>,
    /// A registered kind: its geometry's parameters (what its
    /// [`ScenarioBoundary::Parameters`](crate::registry::ScenarioBoundary::Parameters) reads).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub parameters: Option<toml::Table>,
    /// Motion (module `motion_spec`); default fixed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motion: Option<MotionSpec>,
    /// Moves with the base, exactly (a container shaken as a whole); excludes `motion`.
    #[serde(default, skip_serializing_if = "is_false")]
    pub moves_with_base: bool,
    /// Contact law.
    #[serde(default)]
    pub law: WallLawKind,
    /// Normal stiffness (m g/d); default contact.kn.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kn: Option<f64>,
    /// Restitution; default the particles' (smooth: 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub restitution: Option<f64>,
    /// Dimensional dashpot; default the particles'.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub damping: Option<f64>,
    /// Per-unit-mass γ_n; default the particles'.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gamma_n: Option<f64>,
    /// k_t/k_n; default contact.kappa.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kappa: Option<f64>,
    /// Friction coefficient; default contact.mu.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mu: Option<f64>,
    /// Young's modulus for `hertz-mindlin` (m g/d²); default contact.young.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub young: Option<f64>,
    /// Poisson ratio for `hertz-mindlin`; default contact.poisson.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub poisson: Option<f64>,
    /// `motion` built (its table read) when the scenario was loaded.
    #[serde(skip)]
    pub built_motion: Option<WallMotion>,
    /// The mesh read and placed when the scenario was loaded.
    #[serde(skip)]
    pub built_mesh: Option<LoadedMesh>,
    /// A registered kind's shape, built when the scenario was loaded.
    #[serde(skip)]
    pub built_shape: Option<LoadedShape>,
}

/// A registered kind's shape built from a `[[walls]]` entry, shared (equal when it is the
/// same one).
#[derive(Clone, Debug)]
pub struct LoadedShape(pub Arc<dyn WallShape>);

impl PartialEq for LoadedShape {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
    }
}

/// A mesh read from a `[[walls]]` file, shared (equal when it is the same one).
#[derive(Clone, Debug)]
pub struct LoadedMesh(pub Arc<TriangleMesh>);

impl PartialEq for LoadedMesh {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
    }
}

impl WallSpec {
    /// The key prefix of entry `index` in messages (`walls.2`).
    pub fn key(index: usize) -> String {
        format!("walls.{index}")
    }

    /// Makes the mesh file's and the motion table's paths absolute, relative to `base_dir`.
    pub fn resolve_paths(&mut self, base_dir: Option<&Path>) {
        if let Some(file) = &mut self.file {
            let mut path = PathBuf::from(&*file);
            if path.is_relative()
                && let Some(dir) = base_dir
            {
                path = dir.join(path);
            }
            *file = std::path::absolute(&path).unwrap_or(path).display().to_string();
        }
        if let Some(motion) = &mut self.motion {
            motion.resolve_paths(base_dir);
        }
    }

    /// Checks the entry's keys against its kind, builds its motion and reads its mesh. Errors
    /// name the key (`walls.0.radius`), the value and what is allowed; an STL error names the
    /// file and the triangle.
    pub fn load(&mut self, index: usize, source: &str) -> Result<(), ScenarioError> {
        self.load_with(&crate::registry::Registry::builtin(), None, index, source)
    }

    /// [`WallSpec::load`] with a motion of a kind `registry` knows, its relative paths taken
    /// from `base_dir` (the scenario file's folder).
    pub fn load_with(
        &mut self,
        registry: &crate::registry::Registry,
        base_dir: Option<&std::path::Path>,
        index: usize,
        source: &str,
    ) -> Result<(), ScenarioError> {
        let key = Self::key(index);
        let out_of_range = |field: &str, value: String, allowed: &str| ScenarioError::OutOfRange {
            source_name: source.into(),
            key: format!("{key}.{field}"),
            value,
            allowed: allowed.into(),
        };
        let inconsistent = |message: String| ScenarioError::Inconsistent { source_name: source.into(), message };
        if self.name.is_empty() || self.name == "base" || self.name == "lid" || self.name.contains([',', '"', '\n']) {
            return Err(out_of_range(
                "name",
                format!("'{}'", self.name),
                "a non-empty name other than 'base' and 'lid', without commas, quotes or newlines",
            ));
        }
        let finite = |field: &str, v: [f64; 3]| {
            if v.iter().all(|c| c.is_finite()) {
                Ok(Vec3::from(v))
            } else {
                Err(out_of_range(field, format!("{v:?}"), "finite coordinates"))
            }
        };
        if let WallKind::Registered(kind) = &self.kind {
            // An unknown kind first: a misspelt "cylindr" is named as such, not as an entry whose
            // cylinder keys belong elsewhere.
            registry.check_boundary_kind(kind, &key, source)?;
        }
        let kind_keys: [(&str, bool, WallKind); 7] = [
            ("point", self.point.is_some(), WallKind::Plane),
            ("normal", self.normal.is_some(), WallKind::Plane),
            ("center", self.center.is_some(), WallKind::Cylinder),
            ("radius", self.radius.is_some(), WallKind::Cylinder),
            ("file", self.file.is_some(), WallKind::Mesh),
            ("scale", self.scale.is_some(), WallKind::Mesh),
            ("offset", self.offset.is_some(), WallKind::Mesh),
        ];
        if let Some((field, _, owner)) = kind_keys.iter().find(|(_, given, owner)| *given && *owner != self.kind) {
            return Err(inconsistent(format!(
                "{key}.{field} belongs to kind = \"{}\", not to this entry's kind = \"{}\"",
                owner.name(),
                self.kind.name()
            )));
        }
        if self.parameters.is_some() && !matches!(self.kind, WallKind::Registered(_)) {
            return Err(inconsistent(format!(
                "{key}.parameters belongs to a registered kind, not to the built-in kind = \"{}\" \
                 (which takes its geometry as keys of the entry)",
                self.kind.name()
            )));
        }
        let missing =
            |field: &str| inconsistent(format!("{key}.{field} is required for kind = \"{}\"", self.kind.name()));
        match &self.kind {
            WallKind::Plane => {
                finite("point", self.point.ok_or_else(|| missing("point"))?)?;
                let normal = finite("normal", self.normal.ok_or_else(|| missing("normal"))?)?;
                if normal.norm() == 0.0 {
                    return Err(out_of_range(
                        "normal",
                        format!("{:?}", self.normal.unwrap_or_default()),
                        "a non-zero vector",
                    ));
                }
            }
            WallKind::Cylinder => {
                finite("center", self.center.ok_or_else(|| missing("center"))?)?;
                let radius = self.radius.ok_or_else(|| missing("radius"))?;
                if !(radius > 0.0 && radius.is_finite()) {
                    return Err(out_of_range("radius", crate::validate::number(radius), "a finite value > 0 (d)"));
                }
            }
            WallKind::Mesh => {
                let file = self.file.clone().ok_or_else(|| missing("file"))?;
                let scale = self.scale.unwrap_or(1.0);
                if !(scale > 0.0 && scale.is_finite()) {
                    return Err(out_of_range("scale", crate::validate::number(scale), "a finite value > 0"));
                }
                let offset = finite("offset", self.offset.unwrap_or_default())?;
                let bytes = std::fs::read(&file)
                    .map_err(|e| inconsistent(format!("{key}.file: cannot read the STL file {file}: {e}")))?;
                let triangles =
                    dem_core::parse_stl(&bytes).map_err(|e| inconsistent(format!("{key}.file: {file}: {e}")))?;
                let mesh = TriangleMesh::transformed(&triangles, scale, offset)
                    .map_err(|e| inconsistent(format!("{key}.file: {file}: {e}")))?;
                self.built_mesh = Some(LoadedMesh(Arc::new(mesh)));
            }
            WallKind::Registered(kind) => {
                let parameters = self.parameters.get_or_insert_with(toml::Table::new);
                registry.resolve_boundary(kind, parameters, base_dir, &key, source)?;
                let shape = registry.build_boundary(kind, parameters, base_dir, &key, source)?;
                self.built_shape = Some(LoadedShape(shape));
            }
        }
        if self.moves_with_base && self.motion.is_some() {
            return Err(inconsistent(format!("{key}: give motion or moves_with_base = true, not both")));
        }
        self.built_motion = Some(match &mut self.motion {
            Some(spec) => spec.load(registry, base_dir, &format!("{key}.motion"), source)?,
            None => WallMotion::Fixed,
        });
        Ok(())
    }
}

fn is_false(value: &bool) -> bool {
    !*value
}
