//! Objectives as written in task files ([`ObjectiveSpec`], TOML
//! `[[objective]]` tables or JSON) and their conversion to [`Kind`]s.

use super::*;

/// An objective as written in a task file (TOML `[[objective]]` table or JSON).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectiveSpec {
    /// Kind name (docs/formats.md table).
    pub kind: String,
    /// Optional unique name.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// `point` parameter.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub point: Option<Vec<f64>>,
    /// `dofs` parameter.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dofs: Option<Vec<usize>>,
    /// `phase` parameter (`via_at`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phase: Option<f64>,
    /// `clip` parameter (`clearance`, default 0.2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clip: Option<f64>,
    /// `from` parameter (`direct_path`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub from: Option<Vec<f64>>,
    /// `to` parameter (`direct_path`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub to: Option<Vec<f64>>,
    /// Environment `[x_c, y_c, x_g, y_g]` (`walls`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub env: Option<Vec<f64>>,
    /// Weight (only for additive terms).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weight: Option<f64>,
    /// Additive terms.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub add: Vec<ObjectiveSpec>,
}

impl ObjectiveSpec {
    /// The wall of a `walls` objective: `env = [x_c, y_c, x_g, y_g]` (the
    /// particle task's environment; only the hole center is used), with the
    /// particle task's half sizes [`WALL_HALF_WIDTH`] and
    /// [`HOLE_HALF_HEIGHT`].
    pub(super) fn wall(&self, field: &str) -> Result<WallWithHole> {
        let env = self.env.as_ref().ok_or_else(|| {
            Error::invalid(
                format!("{field}.env"),
                "objective kind \"walls\" needs `env`",
            )
        })?;
        if env.len() != 4 {
            return Err(Error::invalid(
                format!("{field}.env"),
                format!(
                    "the walls objective needs 4 values [xc, yc, xg, yg], got {}",
                    env.len()
                ),
            ));
        }
        check_finite(&format!("{field}.env"), env)?;
        Ok(WallWithHole {
            xc: env[0],
            yc: env[1],
            half_width: WALL_HALF_WIDTH,
            hole_half_height: HOLE_HALF_HEIGHT,
        })
    }

    /// Turn a spec into a kind; `field` names it in errors.
    pub fn to_kind(&self, field: &str) -> Result<Kind> {
        let need = |v: &Option<Vec<f64>>, what: &str| -> Result<Vec<f64>> {
            v.clone().ok_or_else(|| {
                Error::invalid(
                    format!("{field}.{what}"),
                    format!("objective kind {:?} needs `{what}`", self.kind),
                )
            })
        };
        Ok(match self.kind.as_str() {
            "start" => Kind::Start { point: need(&self.point, "point")? },
            "end" => Kind::End { point: need(&self.point, "point")? },
            "via" => Kind::Via {
                point: need(&self.point, "point")?,
                dofs: self.dofs.clone(),
            },
            "via_at" => Kind::ViaAt {
                point: need(&self.point, "point")?,
                phase: self.phase.ok_or_else(|| {
                    Error::invalid(format!("{field}.phase"), "objective kind \"via_at\" needs `phase`")
                })?,
            },
            "walls" => Kind::Walls {
                wall: self.wall(field)?,
            },
            "clearance" => Kind::Clearance {
                point: need(&self.point, "point")?,
                clip: self.clip.unwrap_or(0.2),
                dofs: self.dofs.clone().unwrap_or_else(|| vec![0, 1]),
            },
            "length" => Kind::Length { dofs: self.dofs.clone() },
            "jerk" => Kind::Jerk { dofs: self.dofs.clone() },
            "direct_path" => Kind::DirectPath {
                from: need(&self.from, "from")?,
                to: need(&self.to, "to")?,
            },
            other => {
                return Err(Error::invalid(
                    format!("{field}.kind"),
                    format!(
                        "unknown objective kind {other:?} (known: start, end, via, via_at, walls, clearance, length, jerk, direct_path)"
                    ),
                ))
            }
        })
    }
}

/// Build named objectives from specs (validating kinds, terms and weights).
pub fn objectives_from_specs(specs: &[ObjectiveSpec]) -> Result<Vec<Objective>> {
    let mut items = Vec::new();
    for (i, s) in specs.iter().enumerate() {
        let field = format!("objective[{i}]");
        if s.weight.is_some() {
            return Err(Error::invalid(
                format!("{field}.weight"),
                "`weight` is only allowed on additive terms (under `add`)",
            ));
        }
        let kind = s.to_kind(&field)?;
        let mut add = Vec::new();
        for (j, a) in s.add.iter().enumerate() {
            let f = format!("{field}.add[{j}]");
            if !a.add.is_empty() {
                return Err(Error::invalid(
                    f,
                    "additive terms cannot have terms of their own",
                ));
            }
            let weight = a.weight.ok_or_else(|| {
                Error::invalid(format!("{f}.weight"), "an additive term needs a `weight`")
            })?;
            add.push(Term {
                weight,
                kind: a.to_kind(&f)?,
            });
        }
        items.push((s.name.clone(), kind, add));
    }
    assign_names(items)
}
