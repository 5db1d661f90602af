//! A `[hand]` section resolved against the model: finger joints, their links, pre-shape vectors.

use super::*;

/// Resolves a `[hand]` section against the model: finger joints, their links, pre-shape vectors.
pub(super) fn resolve_hand(
    model: &RobotModel,
    spec: &DexterousSpec,
    path: &Path,
) -> Result<DexterousHand> {
    let joint = |field: String, name: &str| -> Result<usize> {
        model
            .joint_index(name)
            .filter(|&k| model.joints[k].dof.is_some())
            .ok_or_else(|| {
                Error::invalid(
                    path,
                    field,
                    format!("a movable joint of the URDF, not `{name}`"),
                )
            })
    };
    let palm_link = model.link_index(&spec.palm).ok_or_else(|| {
        Error::invalid(
            path,
            "hand.palm",
            format!("a link of the URDF, not `{}`", spec.palm),
        )
    })?;
    let mut fingers = Vec::new();
    for (i, f) in spec.fingers.iter().enumerate() {
        let joints = f
            .joints
            .iter()
            .map(|n| joint(format!("hand.fingers[{i}].joints"), n))
            .collect::<Result<Vec<_>>>()?;
        fingers.push(Finger {
            name: f.name.clone(),
            thumb: f.thumb,
            dofs: joints.iter().filter_map(|&k| model.joints[k].dof).collect(),
            links: joints.iter().map(|&k| model.joints[k].child).collect(),
            joints,
        });
    }
    if !fingers.iter().any(|f| f.thumb) || fingers.iter().all(|f| f.thumb) {
        return Err(Error::invalid(
            path,
            "hand.fingers",
            "one or more thumbs (thumb = true) and one or more fingers",
        ));
    }
    for (field, fraction) in [
        ("hand.stop_effort_fraction", spec.stop_effort_fraction),
        ("hand.squeeze_effort_fraction", spec.squeeze_effort_fraction),
    ] {
        if !(fraction > 0.0 && fraction <= 1.0) {
            return Err(Error::invalid(path, field, "a fraction in (0, 1]"));
        }
    }
    if !(spec.tendon_spring >= 0.0 && spec.tendon_spring.is_finite()) {
        return Err(Error::invalid(
            path,
            "hand.tendon_spring",
            "a stiffness ≥ 0 (N m/rad)",
        ));
    }
    let mut preshapes = Vec::new();
    for (i, p) in spec.preshapes.iter().enumerate() {
        let vector = |which: &str, values: &std::collections::BTreeMap<String, f64>| {
            let mut q = vec![0.0; model.dof_count];
            for (name, &v) in values {
                let field = format!("hand.preshapes[{i}].{which}.{name}");
                let k = joint(field.clone(), name)?;
                let j = &model.joints[k];
                if j.mimic.is_some() {
                    return Err(Error::invalid(
                        path,
                        field,
                        "a driven joint (mimic joints follow their leader)",
                    ));
                }
                if !(j.lower - 1e-9..=j.upper + 1e-9).contains(&v) {
                    return Err(Error::invalid(
                        path,
                        field,
                        format!("within the joint limits [{}, {}]", j.lower, j.upper),
                    ));
                }
                q[j.dof.unwrap_or(0)] = v;
            }
            fill_mimics(model, &mut q);
            Ok(q)
        };
        let closing = p
            .fingers
            .iter()
            .map(|n| {
                fingers.iter().position(|f| &f.name == n).ok_or_else(|| {
                    Error::invalid(
                        path,
                        format!("hand.preshapes[{i}].fingers"),
                        format!("names of hand.fingers, not `{n}`"),
                    )
                })
            })
            .collect::<Result<Vec<_>>>()?;
        let approach = Vector3::from(p.approach);
        if approach.norm() <= 0.5 || !approach.norm().is_finite() {
            return Err(Error::invalid(
                path,
                format!("hand.preshapes[{i}].approach"),
                "a unit vector in the palm frame",
            ));
        }
        preshapes.push(Preshape {
            name: p.name.clone(),
            fingers: closing,
            approach: approach.normalize(),
            open: vector("open", &p.open)?,
            closed: vector("closed", &p.closed)?,
        });
    }
    if preshapes.is_empty() {
        return Err(Error::invalid(
            path,
            "hand.preshapes",
            "at least one pre-shape",
        ));
    }
    Ok(DexterousHand {
        palm_link,
        fingers,
        stop_effort_fraction: spec.stop_effort_fraction,
        close_overshoot: spec.close_overshoot,
        squeeze_effort_fraction: spec.squeeze_effort_fraction,
        distal_coupling: spec.distal_coupling,
        tendon_spring: spec.tendon_spring,
        preshapes,
    })
}
