//! The mass properties MuJoCo's compiler gives a body: its `<inertial>`, or the sum of its
//! geoms' (primitive shapes and meshes, `inertiafromgeom`, `boundmass`, `boundinertia`,
//! `balanceinertia`), for the MJCF import ([`super::Importer`]).

use super::*;

impl Importer<'_> {
    /// A body's mass properties as MuJoCo's compiler makes them: its `<inertial>`, or (with
    /// `inertiafromgeom` true, or auto and no `<inertial>`) the sum of its geoms'; then
    /// `boundmass` and `boundinertia` for every body, a massless one included.
    pub(super) fn body_inertial(
        &mut self,
        el: &El,
        name: &str,
        class: &str,
        local: &Isometry3<f64>,
        fixed: &Isometry3<f64>,
    ) -> Result<Option<Inertial>, MjcfError> {
        let explicit = el.children("inertial").next().is_some();
        let from_geoms = self.compiler.inertia_from_geom.unwrap_or(!explicit);
        let inertial = if from_geoms {
            self.geom_inertial(el, name, class, fixed)?
        } else {
            self.inertial(el, fixed)?
        };
        if inertial.is_some() || self.compiler.bound_mass <= 0.0 {
            return Ok(inertial);
        }
        // A body with no mass of its own gets MuJoCo's bounds: boundmass, boundinertia on
        // every axis, and (as MuJoCo 4.0.1 places it: seen, and reproduced) its centre of mass
        // at the body's own `pos` vector read in the body's frame.
        let com = fixed * Point3::from(local.translation.vector);
        Ok(Some(Inertial::Principal {
            mass: self.compiler.bound_mass,
            com: com.coords.into(),
            moments: [self.compiler.bound_inertia; 3],
            orientation: [1.0, 0.0, 0.0, 0.0],
        }))
    }

    /// The mass properties of a body's geoms (MuJoCo's formulas for its primitive shapes; a
    /// geom's `mass` or else `density` x volume), or None when they have no mass. Mesh geoms
    /// are left out with a warning: their files are not read.
    fn geom_inertial(
        &mut self,
        el: &El,
        body: &str,
        class: &str,
        fixed: &Isometry3<f64>,
    ) -> Result<Option<Inertial>, MjcfError> {
        let mut parts: Vec<(f64, Vector3<f64>, Matrix3<f64>)> = Vec::new();
        for g in el.children("geom") {
            let r = Resolved {
                el: g,
                class: g.get("class").unwrap_or(class).to_string(),
            };
            let gname = g.get("name").unwrap_or("(unnamed)").to_string();
            let group = self.opt_fixed::<1>(&r, "group")?.map_or(0, |[v]| v as i64);
            let [lo, hi] = self.compiler.inertia_groups;
            if group < lo || group > hi {
                continue;
            }
            let kind = self.attr(&r, "type").unwrap_or("sphere").to_string();
            if kind == "mesh" || self.attr(&r, "mesh").is_some() {
                let mesh = self.attr(&r, "mesh").unwrap_or("").to_string();
                match self.mesh(&mesh) {
                    Ok(p) => {
                        let (pose, _) = self.geom_pose_size(&r, g)?;
                        let (mass, per_density) = match self.opt_fixed::<1>(&r, "mass")? {
                            Some([m]) => (m, m / p.measure),
                            None => {
                                let d = self.opt_fixed::<1>(&r, "density")?.map_or(1000.0, |[d]| d);
                                (d * p.measure, d)
                            }
                        };
                        if !(mass.is_finite() && mass >= 0.0) {
                            return Err(self.err(g, format!("geom `{gname}` has mass {mass}")));
                        }
                        let pose = fixed * pose;
                        let rot = pose.rotation.to_rotation_matrix().into_inner();
                        parts.push((
                            mass,
                            (pose * Point3::from(p.com)).coords,
                            rot * (p.inertia * per_density) * rot.transpose(),
                        ));
                    }
                    Err(why) => self.warnings.push(format!(
                        "body `{body}`: mesh geom `{gname}` (mesh `{mesh}`) is left out of the body's mass and inertia: {why} (MuJoCo would count it)"
                    )),
                }
                continue;
            }
            let (pose, size) = self.geom_pose_size(&r, g)?;
            let need = |n: usize| -> Result<(), MjcfError> {
                if size.len() < n || size[..n].iter().any(|x| !x.is_finite() || *x < 0.0) {
                    Err(self.err(
                        g,
                        format!("geom `{gname}` ({kind}) needs {n} non-negative size values"),
                    ))
                } else {
                    Ok(())
                }
            };
            use std::f64::consts::PI;
            // Volume and the moments per unit mass, about the geom's centre in its frame.
            let (volume, unit): (f64, [f64; 3]) = match kind.as_str() {
                "sphere" => {
                    need(1)?;
                    let r = size[0];
                    (4.0 / 3.0 * PI * r.powi(3), [0.4 * r * r; 3])
                }
                "cylinder" => {
                    need(2)?;
                    let (r, h) = (size[0], 2.0 * size[1]);
                    let a = (3.0 * r * r + h * h) / 12.0;
                    (PI * r * r * h, [a, a, r * r / 2.0])
                }
                "capsule" => {
                    need(2)?;
                    let (r, h) = (size[0], 2.0 * size[1]);
                    let v = PI * r * r * h + 4.0 / 3.0 * PI * r.powi(3);
                    // The cylinder and the two hemispheres, each a share of the mass.
                    let sphere = 4.0 * r / (4.0 * r + 3.0 * h);
                    let cyl = 1.0 - sphere;
                    let s = 0.4 * sphere * r * r;
                    let off = sphere * h * (3.0 * r + 2.0 * h) / 8.0;
                    let a = cyl * (3.0 * r * r + h * h) / 12.0 + s + off;
                    (v, [a, a, cyl * r * r / 2.0 + s])
                }
                "ellipsoid" => {
                    need(3)?;
                    let (a, b, c) = (size[0], size[1], size[2]);
                    (
                        4.0 / 3.0 * PI * a * b * c,
                        [
                            (b * b + c * c) / 5.0,
                            (a * a + c * c) / 5.0,
                            (a * a + b * b) / 5.0,
                        ],
                    )
                }
                "box" => {
                    need(3)?;
                    let (a, b, c) = (size[0], size[1], size[2]);
                    (
                        8.0 * a * b * c,
                        [
                            (b * b + c * c) / 3.0,
                            (a * a + c * c) / 3.0,
                            (a * a + b * b) / 3.0,
                        ],
                    )
                }
                other => {
                    self.warnings.push(format!(
                        "body `{body}`: {other} geom `{gname}` is left out of the body's mass and inertia"
                    ));
                    continue;
                }
            };
            let mass = match self.opt_fixed::<1>(&r, "mass")? {
                Some([m]) => m,
                None => self.opt_fixed::<1>(&r, "density")?.map_or(1000.0, |[d]| d) * volume,
            };
            if !(mass.is_finite() && mass >= 0.0) {
                return Err(self.err(g, format!("geom `{gname}` has mass {mass}")));
            }
            let pose = fixed * pose;
            let rot = pose.rotation.to_rotation_matrix().into_inner();
            let inertia = rot
                * Matrix3::from_diagonal(&Vector3::from(unit.map(|u| u * mass)))
                * rot.transpose();
            parts.push((mass, pose.translation.vector, inertia));
        }
        let mass: f64 = parts.iter().map(|p| p.0).sum();
        if mass <= 0.0 {
            return Ok(None);
        }
        let com = parts.iter().map(|p| p.1 * p.0).sum::<Vector3<f64>>() / mass;
        let mut total = Matrix3::zeros();
        for (m, c, i) in &parts {
            let d = c - com;
            total += i + *m * (Matrix3::identity() * d.dot(&d) - d * d.transpose());
        }
        let eig = total.symmetric_eigen();
        let bound = |m: f64| m.max(self.compiler.bound_inertia);
        let mut moments = [eig.eigenvalues[0], eig.eigenvalues[1], eig.eigenvalues[2]].map(bound);
        self.balance(&mut moments);
        let mut axes = eig.eigenvectors;
        if axes.determinant() < 0.0 {
            axes.column_mut(2).neg_mut();
        }
        Ok(Some(Inertial::Principal {
            mass: mass.max(self.compiler.bound_mass),
            com: com.into(),
            moments,
            orientation: quat_array(&UnitQuaternion::from_matrix(&axes)),
        }))
    }

    fn inertial(&self, body: &El, fixed: &Isometry3<f64>) -> Result<Option<Inertial>, MjcfError> {
        let Some(el) = body.children("inertial").next() else {
            return Ok(None);
        };
        let r = Resolved {
            el,
            class: "main".into(),
        };
        let mass = self
            .opt_fixed::<1>(&r, "mass")?
            .ok_or_else(|| self.err(el, "<inertial> needs `mass`"))?[0];
        let mass = mass.max(self.compiler.bound_mass);
        if mass <= 0.0 {
            return Ok(None);
        }
        let pos = self.opt_fixed::<3>(&r, "pos")?.unwrap_or([0.0; 3]);
        let com = fixed * Point3::new(pos[0], pos[1], pos[2]);
        let orientation = fixed.rotation * self.orientation(&r)?;
        let bound = |m: f64| m.max(self.compiler.bound_inertia);
        if let Some(d) = self.opt_fixed::<3>(&r, "diaginertia")? {
            let mut moments = d.map(bound);
            self.balance(&mut moments);
            return Ok(Some(Inertial::Principal {
                mass,
                com: com.coords.into(),
                moments,
                orientation: quat_array(&orientation),
            }));
        }
        if let Some(f) = self.opt_fixed::<6>(&r, "fullinertia")? {
            // fullinertia = ixx iyy izz ixy ixz iyz, in the inertial frame.
            let m = Matrix3::new(f[0], f[3], f[4], f[3], f[1], f[5], f[4], f[5], f[2]);
            let eig = m.symmetric_eigen();
            let mut moments =
                [eig.eigenvalues[0], eig.eigenvalues[1], eig.eigenvalues[2]].map(bound);
            self.balance(&mut moments);
            let mut axes = eig.eigenvectors;
            if axes.determinant() < 0.0 {
                axes.column_mut(2).neg_mut();
            }
            let principal = orientation * UnitQuaternion::from_matrix(&axes);
            return Ok(Some(Inertial::Principal {
                mass,
                com: com.coords.into(),
                moments,
                orientation: quat_array(&principal),
            }));
        }
        Err(self.err(el, "<inertial> needs `diaginertia` or `fullinertia`"))
    }

    /// MuJoCo's `balanceinertia`: moments violating the triangle inequality become their mean.
    fn balance(&self, m: &mut [f64; 3]) {
        let violates = m[0] + m[1] < m[2] || m[0] + m[2] < m[1] || m[1] + m[2] < m[0];
        if self.compiler.balance_inertia && violates {
            let mean = (m[0] + m[1] + m[2]) / 3.0;
            *m = [mean; 3];
        }
    }
}
