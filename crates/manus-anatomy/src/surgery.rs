//! Surgery on a model: operations that take an [`AnatomySpec`] and return a new one.
//!
//! An [`Operation`] is plain data (serde + RON), so a procedure is a file
//! (`fixtures/transfers/`) and the model it produces records every operation applied to it
//! ([`AnatomySpec::operations`]), in order: the result can be reproduced from the original and
//! its own record. [`operate`] never modifies its input, and checks its output like any model
//! ([`crate::compile`]).
//!
//! - [`Operation::Disable`]: remove a muscle (tendon rupture, nerve palsy).
//! - [`Operation::Scale`]: scale a muscle's f_max (partial palsy, weakness).
//! - [`Operation::Transfer`]: detach a donor's tendon and reroute it into a recipient's distal
//!   path (or onto a named site), optionally through pulley sites; the donor keeps its muscle
//!   parameters.
//! - [`Operation::Tension`]: set a muscle's tendon slack length so that its fibre is at a chosen
//!   strain at a chosen posture, the surgeon's intra-operative tensioning. This crate has no
//!   kinematics, so the caller supplies the length computation ([`operate`]'s `tension`).

use std::collections::HashMap;

use crate::spec::{AnatomySpec, MuscleSpec, PathElement, PathWrapSpec, SiteSpec, SlipSpec};

pub use crate::spec::{Anchor, Operation, Tension, Transfer, Via};

/// Why an operation could not be applied. `step` is its index in the list, `operation` its
/// summary.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("operation {} (`{operation}`): {kind}", step + 1)]
pub struct SurgeryError {
    pub step: usize,
    pub operation: String,
    pub kind: SurgeryErrorKind,
}

/// What went wrong in one operation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SurgeryErrorKind {
    #[error("the model has no muscle `{name}` (it has: {known})")]
    UnknownMuscle { name: String, known: String },
    #[error("the model has no site `{name}`; `manus model paths` lists every muscle's sites")]
    UnknownSite { name: String },
    #[error("the model has no body `{name}`")]
    UnknownBody { name: String },
    #[error(
        "`{site}` is not on the path of `{muscle}`; `manus model paths --muscle {muscle}` lists it"
    )]
    NotOnPath { muscle: String, site: String },
    #[error("`{muscle}` has no path element on body `{body}`")]
    NoElementOnBody { muscle: String, body: String },
    #[error(
        "the donor `{muscle}` has no common tendon before its slips (each slip is a whole path); \
         transfer a muscle with one path, or whose slips branch from a common tendon"
    )]
    DonorHasSlips { muscle: String },
    #[error("donor and recipient are both `{muscle}`")]
    SameMuscle { muscle: String },
    #[error("site `{name}` already exists on body `{body}`; give the new pulley another name")]
    SiteExists { name: String, body: String },
    #[error("pulley `{name}`: give both `body` and `pos` for a new site, or neither for an existing one")]
    IncompleteVia { name: String },
    #[error("factor {factor} must be finite and > 0 (to remove a muscle, disable it)")]
    BadFactor { factor: f64 },
    #[error("strain {strain} must be finite and in (-1, 1)")]
    BadStrain { strain: f64 },
    #[error("the rerouted path of `{muscle}` would have a wrap without a site on each side at the join; choose a `join` or `cut` site")]
    WrapAtJoin { muscle: String },
    #[error("`{donor}` or `{recipient}` wraps by OpenSim's rules (path wraps), which a muscle with slips cannot: the transferred muscle would have the recipient's slips; transfer onto a muscle without slips, or end on a site (`attach`)")]
    PathWrapsOntoSlips { donor: String, recipient: String },
    #[error("tensioning: {0}")]
    Tension(String),
    #[error("the operated model is not valid: {0}")]
    Invalid(String),
}

/// Applies `ops` in order to a copy of `spec` and returns the operated model, with `ops`
/// appended to its [`AnatomySpec::operations`] record and each touched muscle's `source` noting
/// what was done. `tension` computes a [`Tension`]: given the model as operated so far, it
/// returns the tendon slack length [m] (the facade `manus::study::surgery` does it with the kinematics
/// and muscle crates). The result is compiled; a model that does not compile is an error.
pub fn operate(
    spec: &AnatomySpec,
    ops: &[Operation],
    tension: &mut dyn FnMut(&AnatomySpec, &Tension) -> Result<f64, String>,
) -> Result<AnatomySpec, SurgeryError> {
    let mut out = spec.clone();
    for (step, op) in ops.iter().enumerate() {
        let fail = |kind| SurgeryError {
            step,
            operation: op.summary(),
            kind,
        };
        apply(&mut out, op, tension).map_err(fail)?;
        crate::compile(&out).map_err(|e| fail(SurgeryErrorKind::Invalid(e.to_string())))?;
        out.operations.push(op.clone());
    }
    Ok(out)
}

fn apply(
    spec: &mut AnatomySpec,
    op: &Operation,
    tension: &mut dyn FnMut(&AnatomySpec, &Tension) -> Result<f64, String>,
) -> Result<(), SurgeryErrorKind> {
    match op {
        Operation::Disable { muscle } => {
            let i = muscle_index(spec, muscle)?;
            spec.muscles.remove(i);
        }
        Operation::Scale { muscle, factor } => {
            if !(factor.is_finite() && *factor > 0.0) {
                return Err(SurgeryErrorKind::BadFactor { factor: *factor });
            }
            let i = muscle_index(spec, muscle)?;
            let m = &mut spec.muscles[i];
            m.f_max *= factor;
            m.source = format!("{}; f_max scaled x {factor} (surgery)", m.source);
        }
        Operation::Transfer(t) => transfer(spec, t)?,
        Operation::Tension(t) => {
            if !(t.strain.is_finite() && t.strain.abs() < 1.0) {
                return Err(SurgeryErrorKind::BadStrain { strain: t.strain });
            }
            let i = muscle_index(spec, &t.muscle)?;
            let lts = tension(spec, t).map_err(SurgeryErrorKind::Tension)?;
            let m = &mut spec.muscles[i];
            m.source = format!(
                "{}; tendon slack length {:.1} -> {:.1} mm by tensioning to strain {} (surgery)",
                m.source,
                m.tendon_slack_length * 1e3,
                lts * 1e3,
                t.strain
            );
            m.tendon_slack_length = lts;
        }
    }
    Ok(())
}

fn muscle_index(spec: &AnatomySpec, name: &str) -> Result<usize, SurgeryErrorKind> {
    spec.muscles
        .iter()
        .position(|m| m.name == name)
        .ok_or_else(|| SurgeryErrorKind::UnknownMuscle {
            name: name.to_string(),
            known: spec
                .muscles
                .iter()
                .map(|m| m.name.as_str())
                .collect::<Vec<_>>()
                .join(", "),
        })
}

/// The body tree and where each path element sits, for the cut and join rules.
struct Tree<'a> {
    parent: HashMap<&'a str, Option<&'a str>>,
    site_body: HashMap<&'a str, &'a str>,
    surface_body: HashMap<&'a str, &'a str>,
}

impl<'a> Tree<'a> {
    fn new(spec: &'a AnatomySpec) -> Self {
        Tree {
            parent: spec
                .bodies
                .iter()
                .map(|b| (b.name.as_str(), b.parent.as_deref()))
                .collect(),
            site_body: spec
                .sites
                .iter()
                .map(|s| (s.name.as_str(), s.body.as_str()))
                .collect(),
            surface_body: spec
                .surfaces
                .iter()
                .map(|s| (s.name.as_str(), s.body.as_str()))
                .collect(),
        }
    }

    fn body_of(&self, e: &PathElement) -> Option<&'a str> {
        match e {
            PathElement::Site(s) | PathElement::Conditional { site: s, .. } => {
                self.site_body.get(s.as_str()).copied()
            }
            PathElement::Wrap { surface, .. } => self.surface_body.get(surface.as_str()).copied(),
        }
    }

    /// The bodies from `body` up to the root, `body` first.
    fn chain(&self, body: &'a str) -> Vec<&'a str> {
        let mut out = vec![body];
        let mut b = body;
        while let Some(Some(p)) = self.parent.get(b) {
            if out.contains(p) {
                break; // a cycle; compile reports it
            }
            out.push(p);
            b = p;
        }
        out
    }

    /// Whether `ancestor` is `body` or one of its ancestors.
    fn is_ancestor_or_self(&self, ancestor: &str, body: &'a str) -> bool {
        self.chain(body).contains(&ancestor)
    }

    /// The most distal body that is an ancestor (or self) of every body in `bodies`.
    fn common_ancestor(&self, bodies: &[&'a str]) -> Option<&'a str> {
        let first = self.chain(bodies.first()?);
        first
            .into_iter()
            .find(|a| bodies.iter().all(|b| self.is_ancestor_or_self(a, b)))
    }
}

/// One branch of a muscle: the path from its origin to one insertion, with its share.
fn branches(m: &MuscleSpec) -> Vec<(Option<&SlipSpec>, Vec<PathElement>)> {
    if m.slips.is_empty() {
        vec![(None, m.path.clone())]
    } else {
        m.slips
            .iter()
            .map(|s| (Some(s), m.path.iter().chain(&s.path).cloned().collect()))
            .collect()
    }
}

fn transfer(spec: &mut AnatomySpec, t: &Transfer) -> Result<(), SurgeryErrorKind> {
    if t.donor == t.recipient {
        return Err(SurgeryErrorKind::SameMuscle {
            muscle: t.donor.clone(),
        });
    }
    let d = muscle_index(spec, &t.donor)?;
    let r = muscle_index(spec, &t.recipient)?;
    let donor = spec.muscles[d].clone();
    let recipient = spec.muscles[r].clone();
    // A donor with slips (EIP into the extensor hood) is cut on its common tendon: its
    // slips go with the part that is cut off.
    if !donor.slips.is_empty() && donor.path.is_empty() {
        return Err(SurgeryErrorKind::DonorHasSlips {
            muscle: donor.name.clone(),
        });
    }
    // New pulley sites first, so that the path rules see them.
    let mut via_path = Vec::new();
    for v in &t.via {
        match (&v.body, v.pos) {
            (None, None) => {
                if !spec.sites.iter().any(|s| s.name == v.name) {
                    return Err(SurgeryErrorKind::UnknownSite {
                        name: v.name.clone(),
                    });
                }
            }
            (Some(body), Some(pos)) => {
                if let Some(s) = spec.sites.iter().find(|s| s.name == v.name) {
                    return Err(SurgeryErrorKind::SiteExists {
                        name: v.name.clone(),
                        body: s.body.clone(),
                    });
                }
                if !spec.bodies.iter().any(|b| &b.name == body) {
                    return Err(SurgeryErrorKind::UnknownBody { name: body.clone() });
                }
                spec.sites.push(SiteSpec {
                    name: v.name.clone(),
                    body: body.clone(),
                    pos,
                    moves: None,
                });
            }
            _ => {
                return Err(SurgeryErrorKind::IncompleteVia {
                    name: v.name.clone(),
                })
            }
        }
        via_path.push(PathElement::Site(v.name.clone()));
    }
    if let Some(site) = &t.attach {
        if !spec.sites.iter().any(|s| &s.name == site) {
            return Err(SurgeryErrorKind::UnknownSite { name: site.clone() });
        }
    }
    let tree = Tree::new(spec);
    let rec_branches = branches(&recipient);
    // The body both insertions descend from (the default cut and join rules); with `attach`,
    // the attachment site is the new insertion.
    let mut ends: Vec<&str> = Vec::new();
    let attach_end = t
        .attach
        .as_ref()
        .map(|site| PathElement::Site(site.clone()));
    let new_ends: Vec<Option<&PathElement>> = match &attach_end {
        Some(e) => vec![Some(e)],
        None => rec_branches.iter().map(|b| b.1.last()).collect(),
    };
    let donor_ends: Vec<Option<&PathElement>> = if donor.slips.is_empty() {
        vec![donor.path.last()]
    } else {
        donor
            .slips
            .iter()
            .map(|s| s.path.last().or(donor.path.last()))
            .collect()
    };
    for e in donor_ends.into_iter().chain(new_ends) {
        if let Some(b) = e.and_then(|e| tree.body_of(e)) {
            ends.push(b);
        }
    }
    let common = tree.common_ancestor(&ends);

    // The donor's kept part.
    let cut = match &t.cut {
        Some(Anchor::Site(s)) => donor
            .path
            .iter()
            .position(|e| matches!(e, PathElement::Site(x) if x == s))
            .ok_or_else(|| SurgeryErrorKind::NotOnPath {
                muscle: donor.name.clone(),
                site: s.clone(),
            })?,
        Some(Anchor::Body(b)) => {
            check_body(spec, b)?;
            donor
                .path
                .iter()
                .rposition(|e| tree.body_of(e) == Some(b.as_str()))
                .ok_or_else(|| SurgeryErrorKind::NoElementOnBody {
                    muscle: donor.name.clone(),
                    body: b.clone(),
                })?
        }
        None => {
            let common = common.unwrap_or_default();
            donor
                .path
                .iter()
                .rposition(|e| {
                    tree.body_of(e)
                        .is_some_and(|b| tree.is_ancestor_or_self(b, common))
                })
                .ok_or_else(|| SurgeryErrorKind::NoElementOnBody {
                    muscle: donor.name.clone(),
                    body: common.to_string(),
                })?
        }
    };
    let mut head: Vec<PathElement> = donor.path[..=cut].to_vec();
    head.extend(via_path);

    // The recipient's part, per branch.
    let tails: Vec<(Option<&SlipSpec>, Vec<PathElement>)> = if let Some(site) = &t.attach {
        vec![(None, vec![PathElement::Site(site.clone())])]
    } else {
        let mut tails = Vec::new();
        for (slip, path) in &rec_branches {
            let start = match &t.join {
                Some(Anchor::Site(s)) => path
                    .iter()
                    .position(|e| matches!(e, PathElement::Site(x) if x == s)),
                Some(Anchor::Body(b)) => {
                    check_body(spec, b)?;
                    path.iter().position(|e| {
                        tree.body_of(e)
                            .is_some_and(|x| tree.is_ancestor_or_self(b, x))
                    })
                }
                None => {
                    let common = common.unwrap_or_default();
                    path.iter().position(|e| {
                        tree.body_of(e)
                            .is_some_and(|x| x != common && tree.is_ancestor_or_self(common, x))
                    })
                }
            };
            if let Some(start) = start {
                tails.push((*slip, path[start..].to_vec()));
            }
        }
        if tails.is_empty() {
            return Err(match &t.join {
                Some(Anchor::Site(s)) => SurgeryErrorKind::NotOnPath {
                    muscle: recipient.name.clone(),
                    site: s.clone(),
                },
                Some(Anchor::Body(b)) => SurgeryErrorKind::NoElementOnBody {
                    muscle: recipient.name.clone(),
                    body: b.clone(),
                },
                None => SurgeryErrorKind::NoElementOnBody {
                    muscle: recipient.name.clone(),
                    body: format!("a body distal of {}", common.unwrap_or_default()),
                },
            });
        }
        tails
    };
    // A wrap at the seam needs a site on each side.
    let seam_ok = |tail: &[PathElement]| {
        let last_is_site = matches!(head.last(), Some(PathElement::Site(_)));
        let first_is_site = matches!(tail.first(), Some(PathElement::Site(_)));
        last_is_site || first_is_site
    };
    if !tails.iter().all(|(_, tail)| seam_ok(tail)) {
        return Err(SurgeryErrorKind::WrapAtJoin {
            muscle: donor.name.clone(),
        });
    }

    let m = &mut spec.muscles[d];
    let what = match &t.attach {
        Some(site) => format!("site {site}"),
        None => recipient.name.clone(),
    };
    m.source = format!(
        "{}; transferred to {what} (surgery: kept its path to {}, then the recipient's)",
        m.source,
        element_name(&donor.path[cut])
    );
    if tails.len() == 1 && tails[0].0.is_none() {
        let (_, tail) = tails.into_iter().next().expect("one tail");
        let recipient_wraps: &[PathWrapSpec] = if t.attach.is_some() {
            &[]
        } else {
            &recipient.path_wraps
        };
        m.path_wraps = transferred_wraps(
            &donor.path_wraps,
            donor.path.len(),
            cut,
            recipient_wraps,
            recipient.path.len(),
            head.len(),
            tail.len(),
        );
        head.extend(tail);
        m.path = head;
        m.slips = Vec::new();
    } else if !donor.path_wraps.is_empty() || !recipient.path_wraps.is_empty() {
        return Err(SurgeryErrorKind::PathWrapsOntoSlips {
            donor: donor.name.clone(),
            recipient: recipient.name.clone(),
        });
    } else {
        // Shares of the slips joined, renormalised (all of them unless a join site names one).
        let total: f64 = tails.iter().map(|(s, _)| s.map_or(1.0, |s| s.share)).sum();
        m.path = head;
        m.slips = tails
            .into_iter()
            .map(|(s, tail)| SlipSpec {
                name: s.map_or_else(|| recipient.name.clone(), |s| s.name.clone()),
                share: s.map_or(1.0, |s| s.share) / total,
                path: tail,
            })
            .collect();
    }
    Ok(())
}

/// The OpenSim path wraps of a transferred path: the donor's over the part of its path it keeps
/// (elements up to `cut`), the recipient's over the part it gives (its last `tail_len`
/// elements), each range clipped to that part and to the segment across the seam, and the
/// recipient's shifted to where its part now starts (`head_len`: the kept part and the pulleys).
fn transferred_wraps(
    donor: &[PathWrapSpec],
    donor_len: usize,
    cut: usize,
    recipient: &[PathWrapSpec],
    recipient_len: usize,
    head_len: usize,
    tail_len: usize,
) -> Vec<PathWrapSpec> {
    let new_len = head_len + tail_len;
    // 1-based, inclusive, as `PathWrapSpec::range`.
    let resolve = |w: &PathWrapSpec, n: usize| w.range.unwrap_or([1, n]);
    let with = |w: &PathWrapSpec, [a, b]: [usize; 2]| PathWrapSpec {
        range: (a > 1 || b < new_len).then_some([a, b]),
        ..w.clone()
    };
    let mut out = Vec::new();
    let kept = cut + 1;
    for w in donor {
        let [a, b] = resolve(w, donor_len);
        if a <= kept {
            // Up to the first element after the cut when the range went on past it.
            let b = if b > kept { kept + 1 } else { b };
            out.push(with(w, [a, b.min(new_len)]));
        }
    }
    let start = recipient_len - tail_len + 1; // the tail's first element, in the recipient
    for w in recipient {
        let [a, b] = resolve(w, recipient_len);
        if b >= start {
            let shift = |i: usize| i + head_len + 1 - start;
            // From the element before the tail when the range began before it.
            let a = if a < start { head_len } else { shift(a) };
            let [a, b] = [a.max(1), shift(b)];
            // The same wrap object over the donor's part too: one wrap over both ranges.
            match out
                .iter_mut()
                .find(|o| (&o.surface, o.quadrant, o.method) == (&w.surface, w.quadrant, w.method))
            {
                Some(o) => {
                    let [oa, ob] = o.range.unwrap_or([1, new_len]);
                    *o = with(w, [oa.min(a), ob.max(b)]);
                }
                None => out.push(with(w, [a, b])),
            }
        }
    }
    out
}

fn element_name(e: &PathElement) -> &str {
    match e {
        PathElement::Site(s) | PathElement::Conditional { site: s, .. } => s,
        PathElement::Wrap { surface, .. } => surface,
    }
}

fn check_body(spec: &AnatomySpec, body: &str) -> Result<(), SurgeryErrorKind> {
    if spec.bodies.iter().any(|b| b.name == body) {
        Ok(())
    } else {
        Err(SurgeryErrorKind::UnknownBody {
            name: body.to_string(),
        })
    }
}
