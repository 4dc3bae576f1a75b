//! Faults as data (`ranc simulate --fault-file FILE`, docs/adaptation.md): each entry says what it
//! changes from a tick on, and entries compose. The built-in kinds of `--fault KIND@TICK` are
//! defined through the same entries (`plant::builtin_faults`). This module knows no plant: the
//! names a file may use are given to [`parse`].
//!
//! ```toml
//! [[fault]]
//! tick = 200
//! action = "move_forward"
//! behaves_as = "move_backward"   # an action runs another action's motion
//!
//! [[fault]]
//! tick = 200
//! sensor = "obj_heading"
//! reads = "inverted"             # or "stuck" with value = <reading>, "delayed" with ticks = k,
//!                                # or "dead" (with value = v: a reading of v reads 0)
//!
//! [[fault]]
//! tick = 200
//! action = "pick_up"
//! fails_with = 0.5               # probability per use; the failure is the plant's own
//!
//! [[fault]]
//! tick = 200
//! action = "move_forward"
//! speed = 0.5                    # fraction of nominal speed
//! ```

/// What a sensor reads under a fault.
#[derive(Clone, Debug, PartialEq)]
pub enum Reading {
    /// The sign flipped (a bool negated, an integer mirrored in its range).
    Inverted,
    /// Always this reading.
    Stuck(f64),
    /// What it read this many ticks ago.
    Delayed(u32),
    /// Reads 0: always, or only where it would read this value.
    Dead(Option<f64>),
}

/// What one fault changes.
#[derive(Clone, Debug, PartialEq)]
pub enum Effect {
    /// The action runs the other action's motion.
    BehavesAs {
        action: String,
        other: String,
    },
    Reads {
        sensor: String,
        reading: Reading,
    },
    /// Each use of the action fails with this probability (pick_up: the object is knocked away;
    /// a motion: that tick does nothing).
    FailsWith {
        action: String,
        probability: f64,
    },
    /// The action moves at this fraction of its nominal speed.
    Speed {
        action: String,
        fraction: f64,
    },
}

/// One fault: its effect from `tick` on (the plant's own tick count).
#[derive(Clone, Debug, PartialEq)]
pub struct FaultSpec {
    pub tick: u64,
    pub effect: Effect,
}

/// Reads a fault file whose faults may name these sensors and actions. Errors name the file, the
/// entry and the key, with what was expected.
pub fn parse(file: &str, text: &str, sensor_names: &[&str], action_names: &[&str]) -> Result<Vec<FaultSpec>, String> {
    let doc: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| format!("{file}: {}", e.message().trim()))?;
    for key in doc.keys() {
        if key != "fault" {
            return Err(format!(
                "{file}: unknown table `{key}`\nhint: a fault file holds `[[fault]]` entries only"
            ));
        }
    }
    let Some(entries) = doc.get("fault") else {
        return Err(format!(
            "{file}: no `[[fault]]` entry\nhint: see docs/adaptation.md, \"Fault files\""
        ));
    };
    let entries = entries
        .as_array()
        .ok_or_else(|| format!("{file}: `fault` must be `[[fault]]` entries (an array of tables)"))?;
    let mut out = Vec::new();
    for (k, e) in entries.iter().enumerate() {
        let at = |msg: String| format!("{file}: fault {}: {msg}", k + 1);
        let t = e.as_table().ok_or_else(|| at("expected a table".into()))?;
        const KEYS: [&str; 9] = [
            "tick",
            "action",
            "behaves_as",
            "sensor",
            "reads",
            "value",
            "ticks",
            "fails_with",
            "speed",
        ];
        if let Some(bad) = t.keys().find(|key| !KEYS.contains(&key.as_str())) {
            return Err(at(format!("unknown key `{bad}`\nhint: keys are {}", KEYS.join(", "))));
        }
        let int = |key: &str| -> Result<Option<i64>, String> {
            match t.get(key) {
                None => Ok(None),
                Some(v) => v
                    .as_integer()
                    .map(Some)
                    .ok_or_else(|| at(format!("`{key}` must be an integer"))),
            }
        };
        let num = |key: &str| -> Result<Option<f64>, String> {
            match t.get(key) {
                None => Ok(None),
                Some(v) => v
                    .as_float()
                    .or_else(|| v.as_integer().map(|i| i as f64))
                    .map(Some)
                    .ok_or_else(|| at(format!("`{key}` must be a number"))),
            }
        };
        let name = |key: &str, known: &[&str]| -> Result<Option<String>, String> {
            match t.get(key) {
                None => Ok(None),
                Some(v) => {
                    let s = v.as_str().ok_or_else(|| at(format!("`{key}` must be a string")))?;
                    if !known.contains(&s) {
                        return Err(at(format!(
                            "`{key}`: the plant has no {} `{s}`; it has: {}",
                            if key == "sensor" { "sensor" } else { "action" },
                            known.join(", ")
                        )));
                    }
                    Ok(Some(s.to_string()))
                }
            }
        };
        let tick = int("tick")?.ok_or_else(|| at("missing `tick` (the tick from which it acts)".into()))?;
        let tick = u64::try_from(tick).map_err(|_| at("`tick` must not be negative".into()))?;
        let action = name("action", action_names)?;
        let sensor = name("sensor", sensor_names)?;
        let behaves_as = name("behaves_as", action_names)?;
        let fails_with = num("fails_with")?;
        let speed = num("speed")?;
        let reads = match t.get("reads") {
            None => None,
            Some(v) => Some(v.as_str().ok_or_else(|| at("`reads` must be a string".into()))?),
        };
        let effect = match (action, sensor) {
            (Some(action), None) => match (behaves_as, fails_with, speed) {
                (Some(other), None, None) => Effect::BehavesAs { action, other },
                (None, Some(p), None) if (0.0..=1.0).contains(&p) => Effect::FailsWith { action, probability: p },
                (None, Some(p), None) => return Err(at(format!("`fails_with` is a probability, 0 to 1; found {p}"))),
                (None, None, Some(f)) if f > 0.0 && f.is_finite() => Effect::Speed { action, fraction: f },
                (None, None, Some(f)) => {
                    return Err(at(format!(
                        "`speed` is a fraction of nominal speed, more than 0; found {f}"
                    )))
                }
                _ => {
                    return Err(at(
                        "an `action` fault needs exactly one of `behaves_as`, `fails_with`, `speed`".into(),
                    ))
                }
            },
            (None, Some(sensor)) => {
                let reading = match reads {
                    Some("inverted") => Reading::Inverted,
                    Some("stuck") => Reading::Stuck(
                        num("value")?.ok_or_else(|| at("`reads = \"stuck\"` needs `value` (the reading)".into()))?,
                    ),
                    Some("delayed") => {
                        let k = int("ticks")?.ok_or_else(|| at("`reads = \"delayed\"` needs `ticks`".into()))?;
                        Reading::Delayed(
                            u32::try_from(k)
                                .ok()
                                .filter(|&k| k >= 1)
                                .ok_or_else(|| at("`ticks` must be 1 or more".into()))?,
                        )
                    }
                    Some("dead") => Reading::Dead(num("value")?),
                    Some(other) => {
                        return Err(at(format!(
                            "`reads = \"{other}\"`: expected \"inverted\", \"stuck\", \"delayed\" or \"dead\""
                        )))
                    }
                    None => return Err(at("a `sensor` fault needs `reads`".into())),
                };
                Effect::Reads { sensor, reading }
            }
            (Some(_), Some(_)) => return Err(at("a fault names an `action` or a `sensor`, not both".into())),
            (None, None) => return Err(at("a fault names an `action` or a `sensor`".into())),
        };
        out.push(FaultSpec { tick, effect });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_issues_example_reads_and_bad_files_say_where_and_what() {
        let text = "[[fault]]\ntick = 200\naction = \"move_forward\"\nbehaves_as = \"move_backward\"\n\n[[fault]]\ntick = 200\nsensor = \"obj_heading\"\nreads = \"inverted\"\n\n[[fault]]\ntick = 200\naction = \"pick_up\"\nfails_with = 0.5\n\n[[fault]]\ntick = 200\naction = \"move_forward\"\nspeed = 0.5\n\n[[fault]]\ntick = 5\nsensor = \"touch\"\nreads = \"delayed\"\nticks = 3\n";
        const SENSORS: [&str; 2] = ["obj_heading", "touch"];
        const ACTIONS: [&str; 4] = ["turn_right", "move_forward", "move_backward", "pick_up"];
        let f = parse("f.toml", text, &SENSORS, &ACTIONS).unwrap();
        assert_eq!(f.len(), 5);
        assert_eq!(
            f[0].effect,
            Effect::BehavesAs {
                action: "move_forward".into(),
                other: "move_backward".into()
            }
        );
        assert_eq!(
            f[4].effect,
            Effect::Reads {
                sensor: "touch".into(),
                reading: Reading::Delayed(3)
            }
        );
        let err = |t: &str| parse("f.toml", t, &SENSORS, &ACTIONS).unwrap_err();
        assert!(err("[[fault]]\naction = \"pick_up\"\nspeed = 2\n").contains("fault 1: missing `tick`"));
        assert!(
            err("[[fault]]\ntick = 1\naction = \"fly\"\nspeed = 2\n").contains("no action `fly`; it has: turn_right")
        );
        assert!(err("[[fault]]\ntick = 1\nsensor = \"touch\"\nreads = \"stuck\"\n").contains("needs `value`"));
        assert!(err("[[fault]]\ntick = 1\naction = \"pick_up\"\nfails_with = 2\n").contains("probability, 0 to 1"));
        assert!(err("[[fault]]\ntick = 1\naction = \"pick_up\"\nspped = 2\n").contains("unknown key `spped`"));
        assert!(err("tick = 1\n").contains("unknown table `tick`"));
        assert!(err("[[fault]\n").starts_with("f.toml: "));
    }
}
