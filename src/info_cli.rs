//! `dfmav info RUN.mcap [--json]`.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

use dfmav_log::review::LogReview;
use dfmav_scenario::review;

use crate::common::{CliError, CommandResult, Outcome};

/// The events the text report lists in full; the rest are counted.
const MAX_EVENTS: usize = 200;

fn text_report(path: &Path, r: &LogReview) -> String {
    let mut out = String::new();
    let get = |key: &str| r.metadata.get(key).map_or("?", String::as_str);
    let _ = writeln!(out, "log       {}", path.display());
    let _ = writeln!(
        out,
        "scenario  {} (hash {}), written by dfmav {}",
        get("name"),
        get("hash"),
        get("version")
    );
    let _ = writeln!(
        out,
        "run       {} s, {} fidelity, {} rebound{}",
        get("duration"),
        get("fidelity"),
        get("rebound"),
        r.last_state_time
            .map(|t| format!(", last state at {t:.3} s"))
            .unwrap_or_default()
    );
    if let Some(o) = r.metadata.get("overrides").filter(|o| !o.is_empty()) {
        let _ = writeln!(out, "overrides {}", o.replace('\n', ", "));
    }
    if let Some(damage) = &r.damage {
        let _ = writeln!(out, "DAMAGED   {damage} (try `dfmav log recover`)");
    }
    let _ = writeln!(out, "\nchannels");
    for c in &r.channels {
        let _ = writeln!(
            out,
            "  {:<20} {:<36} {:>8} messages {:>9.2} Hz",
            c.topic, c.schema, c.messages, c.rate_hz
        );
    }
    let _ = writeln!(out, "\nevents");
    for e in r.events.iter().take(MAX_EVENTS) {
        let _ = writeln!(out, "  {:10.6} s  {:<12} {}", e.t, e.kind, e.description);
    }
    if r.events.len() > MAX_EVENTS {
        let _ = writeln!(
            out,
            "  ... {} more events (all in --json)",
            r.events.len() - MAX_EVENTS
        );
    }
    let _ = writeln!(
        out,
        "\ntermination  {}",
        r.termination
            .as_deref()
            .unwrap_or("none logged (the run was cut short)")
    );
    let _ = writeln!(
        out,
        "\nlargest tracking errors per phase visit (from /dfmav/state)\n  {:<18} {:>9} {:>9} {:>10} {:>10} {:>12} {:>10} {:>16}",
        "phase",
        "from s",
        "to s",
        "|x~| m",
        "|z~| m",
        "|theta~| rad",
        "|beta~| m",
        "theta* step deg"
    );
    for p in &r.phases {
        let _ = writeln!(
            out,
            "  {:<18} {:>9.3} {:>9.3} {:>10.4} {:>10.4} {:>12.4} {:>10.4} {:>16.2}",
            p.name,
            p.start,
            p.end,
            p.max_error_x,
            p.max_error_z,
            p.max_error_theta,
            p.max_error_beta,
            p.max_step_theta_ref.to_degrees()
        );
    }
    if let Some(e) = &r.estimation {
        let _ = writeln!(
            out,
            "\nestimation (/dfmav/estimate against the true state, {} valid ticks, {} waiting, {} divergences)",
            e.ticks_valid, e.ticks_waiting, e.divergences
        );
        let _ = writeln!(
            out,
            "  RMS error      position {:.3} mm, velocity {:.2} mm/s, pitch {:.3} mrad",
            e.rms_position * 1e3,
            e.rms_velocity * 1e3,
            e.rms_theta * 1e3
        );
        let _ = writeln!(
            out,
            "  worst          position {:.3} mm at {:.3} s",
            e.max_position * 1e3,
            e.max_position_at
        );
        let [wx, wz, wt] = e.within_3_sigma.map(|w| w * 100.0);
        let _ = writeln!(
            out,
            "  within 3 sigma x {wx:.1} %, z {wz:.1} %, theta {wt:.1} %"
        );
        let [fused, rejected, skipped] = e.fixes;
        let _ = writeln!(
            out,
            "  fixes          {fused} fused, {rejected} rejected, {skipped} skipped"
        );
        let _ = writeln!(
            out,
            "  biases         gyro {:.3} mrad/s, accelerometer x {:.4} z {:.4} m/s^2",
            e.biases[0] * 1e3,
            e.biases[1],
            e.biases[2]
        );
        let _ = writeln!(
            out,
            "  wall           {:.4} m{}",
            e.wall,
            e.wall_error
                .map(|d| format!(" ({:+.2} mm from the true wall)", d * 1e3))
                .unwrap_or_default()
        );
    }
    let _ = writeln!(
        out,
        "\ninputs inside the box  {}",
        match r.inputs_in_box {
            Some(true) => "yes",
            Some(false) => "NO",
            None => "unknown (the scenario in the metadata cannot be rebuilt)",
        }
    );
    out
}

/// `dfmav info`: 0 for a readable log (damaged or not), 2 when the file is not a log.
pub fn info_command(path: &Path, json: bool) -> CommandResult {
    let r = match review(path) {
        Ok(r) => r,
        Err(e) => return Err(CliError::invalid(e)),
    };
    if json {
        match serde_json::to_string_pretty(&r) {
            // A closed pipe (`| head`) ends the output quietly.
            Ok(text) => drop(writeln!(std::io::stdout().lock(), "{text}")),
            Err(e) => {
                return Err(CliError::failed(format!("cannot encode the review: {e}")));
            }
        }
    } else {
        drop(write!(
            std::io::stdout().lock(),
            "{}",
            text_report(path, &r)
        ));
    }
    Ok(Outcome::Success)
}
