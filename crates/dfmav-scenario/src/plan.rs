//! `[plan]`: a built-in plan or phases, checked and converted into a [`Plan`].

use dfmav_control::{
    ApproachSpec, FaultKind, Goal, MAX_TRIGGERS, Next, PAPER_PLAN_F64, Phase, Plan, PlanErrorKind,
    Primitive, ROBUST_PHASES, Shape, Source, Trigger, robust_plan,
};
use dfmav_model::{Intervals, Params};

use super::check::Checker;
use super::spec::{
    EventSpec, FaultSpec, LawKind, LawSpec, PhaseSpec, PlanSpec, ShapeSpec, SourceSpec, TriggerSpec,
};
use crate::error::ScenarioError;
use dfmav_sim::MAX_PHASES;

impl SourceSpec {
    fn convert(self, c: &Checker<'_>, key: &str) -> Result<Source<f64>, ScenarioError> {
        Ok(match self {
            Self::Value(v) => Source::Given(c.number(key, v)?),
            Self::Keep => Source::Keep,
            Self::Measured => Source::Measured,
        })
    }
}

/// Rebounds in a row that raise a fault in a custom plan by default (SPEC 9's three).
const CUSTOM_MAX_REBOUNDS: u8 = 3;

impl PlanSpec {
    /// The plan and its phase names, by index.
    pub(crate) fn convert(
        &self,
        params: &Params<f64>,
        intervals: &Intervals<f64>,
        c: &Checker<'_>,
    ) -> Result<(Plan<f64, MAX_PHASES>, Vec<String>), ScenarioError> {
        let dwell_nanos = c.nanos("plan.min_dwell", self.min_dwell)?;
        if let Some(rebounds) = self.max_rebounds {
            c.count("plan.max_rebounds", u64::from(rebounds))?;
        }
        let jerk = c.number("plan.max_jerk", self.max_jerk)?;
        let max_jerk = (jerk > 0.0).then_some(jerk);
        if let Some(builtin) = &self.builtin {
            let mut plan = self.builtin_plan(builtin, params, intervals, c)?;
            plan.min_dwell_nanos = dwell_nanos;
            plan.max_rebounds = self.max_rebounds.unwrap_or(plan.max_rebounds);
            plan.max_jerk = max_jerk;
            let names = plan.phases().map(|p| p.name.to_owned()).collect();
            return Ok((plan, names));
        }
        let (mut plan, names) = self.custom_plan(c)?;
        plan.min_dwell_nanos = dwell_nanos;
        plan.max_rebounds = self.max_rebounds.unwrap_or(CUSTOM_MAX_REBOUNDS);
        plan.max_jerk = max_jerk;
        plan.validate().map_err(|e| {
            let key = match e.phase {
                Some(p) => format!("plan.phase[{p}]"),
                None => "plan".to_owned(),
            };
            let mut message = e.to_string();
            if let PlanErrorKind::SpecialShape(_) = e.kind {
                message.push_str(
                    " (set `plan.recovery`, `plan.safe_free_flight`, `plan.safe_contact` and `plan.docked`)",
                );
            }
            c.error(&key, message)
        })?;
        Ok((plan, names))
    }

    /// `builtin = "paper"` or `"robust"`, alone.
    fn builtin_plan(
        &self,
        builtin: &str,
        params: &Params<f64>,
        intervals: &Intervals<f64>,
        c: &Checker<'_>,
    ) -> Result<Plan<f64, MAX_PHASES>, ScenarioError> {
        if !self.phase.is_empty() {
            return Err(c.blame(
                &["plan.builtin", "plan.phase"],
                "give either `builtin` or phases, not both",
            ));
        }
        if self.goal.is_some() {
            return Err(c.error(
                "plan.goal",
                "the built-in plans have their own goal (a release, then `depart`); `goal` names the goal phase of a custom plan",
            ));
        }
        if self.approach.is_some() && builtin != "robust" {
            return Err(c.error(
                "plan.approach",
                "only `builtin = \"robust\"` has a designed approach",
            ));
        }
        let plan = match builtin {
            "paper" => PAPER_PLAN_F64.resized(),
            // The approach is designed for the controller's nominal values and intervals.
            "robust" => self.robust(params, intervals, c)?.resized(),
            _ => {
                return Err(c.error(
                    "plan.builtin",
                    format!("unknown plan `{builtin}`, expected `paper` or `robust`"),
                ));
            }
        };
        Ok(plan)
    }

    /// The `[[plan.phase]]` tables, their names checked, and the special phases; not yet
    /// validated as a whole.
    fn custom_plan(
        &self,
        c: &Checker<'_>,
    ) -> Result<(Plan<f64, MAX_PHASES>, Vec<String>), ScenarioError> {
        if self.phase.is_empty() {
            return Err(c.error(
                "plan",
                "the plan is empty: give `builtin = \"paper\"` or at least one `[[plan.phase]]`",
            ));
        }
        if self.approach.is_some() {
            return Err(c.error(
                "plan.approach",
                "only `builtin = \"robust\"` has a designed approach",
            ));
        }
        c.length("plan.phase", self.phase.len())?;
        let names: Vec<String> = self.phase.iter().map(|p| p.name.clone()).collect();
        check_names(&names, c)?;
        let find = |key: &str, name: &str| -> Result<u8, ScenarioError> {
            names
                .iter()
                .position(|n| n == name)
                .and_then(|p| u8::try_from(p).ok())
                .ok_or_else(|| {
                    c.error(
                        key,
                        format!("no phase is named `{name}` (phases: {})", names.join(", ")),
                    )
                })
        };
        let mut plan = Plan::<f64, MAX_PHASES>::new();
        for (k, phase) in self.phase.iter().enumerate() {
            let _ = plan.try_push(phase_of(k, phase, c, &find)?);
        }
        let special = |field: &str, value: &Option<String>, default: u8| match value {
            Some(name) => find(&format!("plan.{field}"), name),
            None => Ok(default),
        };
        let first_of = |in_contact: bool| {
            self.phase
                .iter()
                .position(|p| (p.shape != ShapeSpec::Lateral) == in_contact)
                .and_then(|p| u8::try_from(p).ok())
                .unwrap_or(0)
        };
        plan.start = special("start", &self.start, 0)?;
        if self
            .phase
            .get(usize::from(plan.start))
            .is_some_and(|p| p.shape != ShapeSpec::Lateral)
        {
            return Err(c.blame(
                &["plan.start", &format!("plan.phase[{}].shape", plan.start)],
                "the start phase must be a free-flight (`lateral`) phase: every run starts in free flight",
            ));
        }
        plan.recovery = special("recovery", &self.recovery, first_of(false))?;
        plan.safe_free_flight = special("safe_free_flight", &self.safe_free_flight, plan.recovery)?;
        plan.safe_contact = special("safe_contact", &self.safe_contact, first_of(true))?;
        plan.docked = match &self.docked {
            Some(name) => Some(find("plan.docked", name)?),
            None => None,
        };
        plan.goal = match &self.goal {
            Some(name) => Goal::Phase {
                phase: find("plan.goal", name)?,
                after_release: false,
            },
            None => Goal::Duration,
        };
        Ok((plan, names))
    }
}

/// Every phase name non-empty, short enough and used once.
fn check_names(names: &[String], c: &Checker<'_>) -> Result<(), ScenarioError> {
    for (k, name) in names.iter().enumerate() {
        if name.is_empty() {
            return Err(c.error(
                &format!("plan.phase[{k}].name"),
                "expected a non-empty name",
            ));
        }
        if name.len() > super::MAX_PHASE_NAME_LEN {
            return Err(c.error(
                &format!("plan.phase[{k}].name"),
                format!(
                    "expected at most {} bytes, found {}",
                    super::MAX_PHASE_NAME_LEN,
                    name.len()
                ),
            ));
        }
        if names[..k].contains(name) {
            return Err(c.error(
                &format!("plan.phase[{k}].name"),
                format!("the phase name `{name}` is used twice"),
            ));
        }
    }
    Ok(())
}

/// The phase of `[[plan.phase]]` number `k`; `find` resolves a phase name to its index.
fn phase_of(
    k: usize,
    phase: &PhaseSpec,
    c: &Checker<'_>,
    find: &dyn Fn(&str, &str) -> Result<u8, ScenarioError>,
) -> Result<Phase<f64>, ScenarioError> {
    let base = format!("plan.phase[{k}]");
    let constant = phase.constant.convert(c, &format!("{base}.constant"))?;
    let shape = match phase.shape {
        ShapeSpec::Lateral => Shape::Lateral { height: constant },
        ShapeSpec::Slide => Shape::Slide { pitch: constant },
        ShapeSpec::Rotate => Shape::Rotate { height: constant },
    };
    let law = phase.law.convert(c, &format!("{base}.law"))?;
    // `Phase::name` is a `&'static str` (firmware plans are consts); scenario phases
    // keep their names in `Scenario::phase_names`.
    let mut built = Phase::new(
        "scenario",
        shape,
        phase.value.convert(c, &format!("{base}.value"))?,
        phase.rate.convert(c, &format!("{base}.rate"))?,
        law,
    );
    c.length(&format!("{base}.triggers"), phase.triggers.len())?;
    if phase.triggers.len() > MAX_TRIGGERS {
        return Err(c.error(
            &format!("{base}.triggers"),
            format!(
                "at most {MAX_TRIGGERS} triggers per phase, found {}",
                phase.triggers.len()
            ),
        ));
    }
    for (j, trigger) in phase.triggers.iter().enumerate() {
        let key = format!("{base}.triggers[{j}]");
        built = built.on(trigger.condition(c, &key)?, trigger.next(c, &key, find)?);
    }
    Ok(built)
}

impl PlanSpec {
    /// The `robust` plan, its approach designed for the controller's nominal values and
    /// intervals.
    fn robust(
        &self,
        params: &Params<f64>,
        intervals: &Intervals<f64>,
        c: &Checker<'_>,
    ) -> Result<Plan<f64, ROBUST_PHASES>, ScenarioError> {
        let keys = self.approach.clone().unwrap_or_default();
        let standard = ApproachSpec::standard();
        let approach = ApproachSpec {
            margin: c
                .optional("plan.approach.margin", keys.margin)?
                .unwrap_or(standard.margin),
            max_contact_speed: c
                .optional("plan.approach.max_contact_speed", keys.max_contact_speed)?
                .unwrap_or(standard.max_contact_speed),
            near_contact_speed: c
                .optional("plan.approach.near_contact_speed", keys.near_contact_speed)?
                .unwrap_or(standard.near_contact_speed),
            redock_accel: c
                .optional("plan.approach.redock_accel", keys.redock_accel)?
                .unwrap_or(standard.redock_accel),
            redock_rate: c
                .optional("plan.approach.redock_rate", keys.redock_rate)?
                .unwrap_or(standard.redock_rate),
            redock_restitution: c
                .optional("plan.approach.redock_restitution", keys.redock_restitution)?
                .unwrap_or(standard.redock_restitution),
            ..standard
        };
        let key = if self.approach.is_some() {
            "plan.approach"
        } else {
            "plan.builtin"
        };
        let (robust, _) =
            robust_plan(params, intervals, &approach).map_err(|e| c.error(key, e.to_string()))?;
        Ok(robust)
    }
}

impl LawSpec {
    fn convert(&self, c: &Checker<'_>, key: &str) -> Result<Primitive<f64>, ScenarioError> {
        let kind = self.kind.name();
        let article = if kind.starts_with(['a', 'e', 'i', 'o', 'u']) {
            "an"
        } else {
            "a"
        };
        let field = |name: &str| format!("{key}.{name}");
        let kind_key = field("kind");
        let need = |name: &str, value: Option<f64>| match value {
            Some(v) => c.number(&field(name), v),
            None => Err(c.blame(
                &[&kind_key, key],
                format!("{article} `{kind}` law needs `{name}`"),
            )),
        };
        let unexpected = |name: &str, value: Option<f64>| match value {
            Some(_) => Err(c.blame(
                &[&field(name), &kind_key],
                format!("not used by {article} `{kind}` law"),
            )),
            None => Ok(()),
        };
        Ok(match self.kind {
            LawKind::Coast => {
                unexpected("gain", self.gain)?;
                unexpected("accel", self.accel)?;
                unexpected("until_rate", self.until_rate)?;
                unexpected("peak_rate", self.peak_rate)?;
                unexpected("duration", self.duration)?;
                Primitive::Coast
            }
            LawKind::Accelerate => {
                unexpected("gain", self.gain)?;
                unexpected("peak_rate", self.peak_rate)?;
                unexpected("duration", self.duration)?;
                Primitive::Accelerate {
                    accel: need("accel", self.accel)?,
                    until_rate: c.optional(&field("until_rate"), self.until_rate)?,
                }
            }
            LawKind::Trapezoid => {
                unexpected("gain", self.gain)?;
                unexpected("until_rate", self.until_rate)?;
                let peak_rate = need("peak_rate", self.peak_rate)?;
                let accel = need("accel", self.accel)?;
                let duration = need("duration", self.duration)?;
                if accel <= 0.0 {
                    return Err(c.error(
                        &field("accel"),
                        format!(
                            "a trapezoid needs a ramp acceleration greater than 0, found {accel}"
                        ),
                    ));
                }
                let ramps = 2.0 * peak_rate.abs() / accel;
                if ramps > duration {
                    return Err(c.blame(
                        &[&field("duration"), &field("peak_rate"), &field("accel")],
                        format!(
                            "the ramps to {peak_rate} and back at {accel} take {ramps:.3} s, longer than the duration {duration} s"
                        ),
                    ));
                }
                Primitive::Trapezoid {
                    peak_rate,
                    accel,
                    duration,
                }
            }
            LawKind::Exponential => {
                unexpected("accel", self.accel)?;
                unexpected("peak_rate", self.peak_rate)?;
                unexpected("duration", self.duration)?;
                let gain = need("gain", self.gain)?;
                let until_rate = need("until_rate", self.until_rate)?;
                if gain <= 0.0 {
                    return Err(c.error(
                        &field("gain"),
                        format!("an exponential law needs a gain greater than 0, found {gain}"),
                    ));
                }
                if until_rate == 0.0 {
                    return Err(c.error(
                        &field("until_rate"),
                        "expected a finite, non-zero rate, found 0",
                    ));
                }
                Primitive::Exponential { gain, until_rate }
            }
        })
    }
}

impl TriggerSpec {
    fn condition(&self, c: &Checker<'_>, key: &str) -> Result<Trigger<f64>, ScenarioError> {
        let conditions = [
            self.elapsed.is_some(),
            self.at.is_some(),
            self.on.is_some(),
            self.wall_distance_below.is_some(),
            self.value_below.is_some(),
            self.value_above.is_some(),
        ];
        if conditions.iter().filter(|c| **c).count() != 1 {
            return Err(c.error(
                key,
                "give exactly one condition: `elapsed`, `at`, `on`, `wall_distance_below`, `value_below` or `value_above`",
            ));
        }
        let field = |name: &str| format!("{key}.{name}");
        Ok(if let Some(v) = self.elapsed {
            Trigger::Elapsed(c.nanos(&field("elapsed"), v)?)
        } else if let Some(v) = self.at {
            Trigger::AtTime(c.nanos(&field("at"), v)?)
        } else if let Some(event) = self.on {
            match event {
                EventSpec::ContactMade => Trigger::ContactMade,
                EventSpec::Docked => Trigger::Docked,
                EventSpec::Rebound => Trigger::Rebound,
                EventSpec::ContactLost => Trigger::ContactLost,
            }
        } else if let Some(v) = self.wall_distance_below {
            Trigger::WallDistanceBelow(c.number(&field("wall_distance_below"), v)?)
        } else if let Some(v) = self.value_below {
            Trigger::ValueBelow(c.number(&field("value_below"), v)?)
        } else {
            let v = self.value_above.unwrap_or(f64::NAN);
            Trigger::ValueAbove(c.number(&field("value_above"), v)?)
        })
    }

    fn next(
        &self,
        c: &Checker<'_>,
        key: &str,
        find: &dyn Fn(&str, &str) -> Result<u8, ScenarioError>,
    ) -> Result<Next, ScenarioError> {
        match (&self.next, self.fault) {
            (Some(name), None) => Ok(Next::Phase(find(&format!("{key}.next"), name)?)),
            (None, Some(fault)) => Ok(Next::Fault(match fault {
                FaultSpec::ContactLost => FaultKind::ContactLost,
                FaultSpec::UndockFailed => FaultKind::UndockFailed,
                FaultSpec::UnplannedContact => FaultKind::UnplannedContact,
                FaultSpec::RepeatedRebounds => FaultKind::RepeatedRebounds,
            })),
            _ => Err(c.error(key, "give exactly one of `next` (a phase name) and `fault`")),
        }
    }
}
