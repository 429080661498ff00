//! `dfmav plot`: the outcome map of a small sweep and the figures of a small run's log are PNGs
//! of the documented size (with text drawn from the bundled font) and SVGs of the same size; a
//! log without impacts and a log cut short give the figures they can and name the others.

use std::path::Path;
use std::process::{Command, Output};

fn dfmav(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dfmav"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap()
}

#[test]
fn the_outcome_map_of_a_small_sweep_is_an_image_of_the_documented_size() {
    let dir = tempfile::tempdir().unwrap();
    let root = env!("CARGO_MANIFEST_DIR");
    let scenario = format!("{root}/scenarios/envelope_approach.toml");
    let sweep = format!(
        "scenario = {scenario:?}\n[[vary]]\nkey = \"plan.phase[1].law.until_rate\"\ngrid = [0.2, 0.4]\n[[vary]]\nkey = \"plan.phase[2].law.accel\"\ngrid = [0.0, 0.5]\n"
    );
    std::fs::write(dir.path().join("s.toml"), sweep).unwrap();
    let run = dfmav(&["sweep", "s.toml", "-o", "r.csv", "-q"], dir.path());
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let args = [
        "plot",
        "r.csv",
        "--x",
        "plan.phase[1].law.until_rate",
        "--y",
        "plan.phase[2].law.accel",
        "--x-label",
        "approach speed, m/s",
        "--envelope",
        &scenario,
        "-o",
        "figures",
    ];
    let plot = dfmav(&args, dir.path());
    assert!(
        plot.status.success(),
        "{}",
        String::from_utf8_lossy(&plot.stderr)
    );
    let stem = dir
        .path()
        .join("figures/outcome_plan_phase_1__law_until_rate_plan_phase_2__law_accel");
    let (width, height) = dfmav::plot::FIGURE_SIZE;
    let png = std::fs::read(stem.with_extension("png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    assert_eq!(u32::from_be_bytes(png[16..20].try_into().unwrap()), width);
    assert_eq!(u32::from_be_bytes(png[20..24].try_into().unwrap()), height);
    let pixels = image::load_from_memory(&png).unwrap().to_rgb8();
    // Not blank: white background, coloured markers, the blue line, dark text.
    let distinct: std::collections::BTreeSet<[u8; 3]> = pixels.pixels().map(|p| p.0).collect();
    assert!(distinct.len() > 20, "{} colours", distinct.len());
    let green = pixels
        .pixels()
        .filter(|p| p.0 == [0x1a, 0x9e, 0x4a])
        .count();
    let orange = pixels
        .pixels()
        .filter(|p| p.0 == [0xe0, 0x7b, 0x00])
        .count();
    assert!(
        green > 500 && orange > 500,
        "green {green}, orange {orange}"
    );
    let svg = std::fs::read_to_string(stem.with_extension("svg")).unwrap();
    assert!(
        svg.contains(&format!("width=\"{width}\""))
            && svg.contains(&format!("height=\"{height}\""))
    );
    assert!(svg.contains("approach speed, m/s") && svg.contains("SPEC 5.2"));
    // One slice of the rows: the file name says which.
    let mut slice = args.to_vec();
    slice.extend(["--where", "plan.phase[1].law.until_rate=0.2"]);
    let sliced = dfmav(&slice, dir.path());
    assert!(
        sliced.status.success(),
        "{}",
        String::from_utf8_lossy(&sliced.stderr)
    );
    let name = "outcome_plan_phase_1__law_until_rate_plan_phase_2__law_accel_where_plan_phase_1__law_until_rate_0_2.svg";
    let svg = std::fs::read_to_string(dir.path().join("figures").join(name)).unwrap();
    assert!(svg.contains("(2 runs)"), "{svg}");
    // Existing figures are not replaced without --force; a missing column is named.
    let again = dfmav(&args, dir.path());
    assert_eq!(again.status.code(), Some(2));
    let bad = dfmav(
        &["plot", "r.csv", "--x", "nope", "--y", "run", "-o", "f2"],
        dir.path(),
    );
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("no column `nope`"));
}

/// The figures a `dfmav plot RUN.mcap` printed, as file names.
fn written(out: &Output) -> Vec<String> {
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| {
            Path::new(l)
                .file_name()
                .unwrap()
                .to_string_lossy()
                .into_owned()
        })
        .collect()
}

/// A PNG of the documented run-figure size that is not blank, and an SVG of the same size that
/// is one complete document with its axis titles.
fn check_figure(dir: &Path, stem: &str) -> String {
    let (width, height) = dfmav::plot::RUN_FIGURE_SIZE;
    let png = std::fs::read(dir.join(format!("{stem}.png"))).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{stem}");
    assert_eq!(u32::from_be_bytes(png[16..20].try_into().unwrap()), width);
    assert_eq!(u32::from_be_bytes(png[20..24].try_into().unwrap()), height);
    let pixels = image::load_from_memory(&png).unwrap().to_rgb8();
    let distinct: std::collections::BTreeSet<[u8; 3]> = pixels.pixels().map(|p| p.0).collect();
    assert!(distinct.len() > 20, "{stem}: {} colours", distinct.len());
    let white = pixels.pixels().filter(|p| p.0 == [255, 255, 255]).count();
    assert!(white < pixels.len() * 95 / 100, "{stem}: almost blank");
    let svg = std::fs::read_to_string(dir.join(format!("{stem}.svg"))).unwrap();
    assert!(svg.trim_start().starts_with("<svg"), "{stem}");
    assert!(svg.trim_end().ends_with("</svg>"), "{stem}");
    assert!(
        svg.contains(&format!("width=\"{width}\""))
            && svg.contains(&format!("height=\"{height}\"")),
        "{stem}"
    );
    assert_eq!(svg.matches("<svg").count(), 1, "{stem}: one document");
    svg
}

fn run_log(dir: &Path, name: &str, duration: &str) {
    let scenario = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/envelope_approach.toml"
    );
    let run = dfmav(
        &[
            "run",
            scenario,
            "-o",
            name,
            "-q",
            "--set",
            &format!("run.duration={duration}"),
            // A firm push: an inelastic first impact, so that the run has a wall phase.
            "--set",
            "plan.phase[2].law.accel=0.4",
        ],
        dir,
    );
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
}

#[test]
fn the_figures_of_a_small_run_are_images_of_the_documented_size() {
    let dir = tempfile::tempdir().unwrap();
    // Hover, approach, push, an inelastic impact at 8.36 s, hold on the wall.
    run_log(dir.path(), "small.mcap", "10.0");
    let plot = dfmav(&["plot", "small.mcap", "-o", "figures"], dir.path());
    assert!(
        plot.status.success(),
        "{}",
        String::from_utf8_lossy(&plot.stderr)
    );
    let stems = [
        "small_path",
        "small_ff_1_hover",
        "small_ff_2_approach",
        "small_ff_3_push",
        "small_vi",
        "small_inputs",
        "small_impact_1",
        "small_zoom_impact_1",
    ];
    let expected: Vec<String> = stems
        .iter()
        .flat_map(|s| [format!("{s}.png"), format!("{s}.svg")])
        .collect();
    assert_eq!(written(&plot), expected);
    assert_eq!(
        String::from_utf8_lossy(&plot.stderr),
        "not drawn: release window: no release in the log\n"
    );
    let figures = dir.path().join("figures");
    let svgs: Vec<String> = stems.iter().map(|s| check_figure(&figures, s)).collect();
    // Every axis has its unit; the impact window shows the threshold of SPEC 5.2.
    assert!(svgs[0].contains("x, m") && svgs[0].contains("z, m"));
    assert!(svgs[1].contains("time, s") && svgs[1].contains("theta, deg"));
    assert!(svgs[4].contains("beta, m") && svgs[4].contains("wall contact (VI)"));
    assert!(
        svgs[5].contains("u_M, N") && svgs[5].contains("u_F, deg") && svgs[5].contains("force, N")
    );
    assert!(svgs[5].contains("impact 1 (inelastic)"));
    assert!(svgs[6].contains("nu, mm") && svgs[6].contains("inelastic above 2.2547 N s/m"));
    // The impact's zoom shows every state around it, inputs commanded and applied; the path
    // has its inset of the wall region.
    assert!(svgs[7].contains("impact 1 (inelastic) at t = ") && svgs[7].contains("xdot, m/s"));
    assert!(svgs[7].contains("u_M (commanded)") && svgs[7].contains("alpha_V, m"));
    assert!(svgs[0].contains("wall region, zoomed") && svgs[0].contains("inset below"));
    // Existing figures are kept without --force (and named), replaced with it.
    let before = std::fs::read(figures.join("small_path.png")).unwrap();
    let again = dfmav(&["plot", "small.mcap", "-o", "figures"], dir.path());
    assert_eq!(again.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&again.stderr).contains("small_path.png"));
    assert_eq!(
        std::fs::read(figures.join("small_path.png")).unwrap(),
        before
    );
    let forced = dfmav(
        &["plot", "small.mcap", "-o", "figures", "--force"],
        dir.path(),
    );
    assert!(forced.status.success());
    assert_eq!(
        std::fs::read(figures.join("small_path.png")).unwrap(),
        before
    );
    // Outcome-map options on a log are refused; other files are refused by name.
    let map_only = dfmav(&["plot", "small.mcap", "--x", "a", "-o", "f"], dir.path());
    assert_eq!(map_only.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&map_only.stderr)
            .contains("--x is for the figures of a results CSV")
    );
    std::fs::write(dir.path().join("notes.txt"), "x").unwrap();
    let other = dfmav(&["plot", "notes.txt", "-o", "f"], dir.path());
    assert_eq!(other.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&other.stderr).contains("(.csv) or a run's MCAP log (.mcap)"));
}

#[test]
fn a_log_without_impacts_gives_the_figures_it_can_and_names_the_others() {
    let dir = tempfile::tempdir().unwrap();
    run_log(dir.path(), "hover.mcap", "3.0");
    let plot = dfmav(&["plot", "hover.mcap", "-o", "figures"], dir.path());
    assert!(
        plot.status.success(),
        "{}",
        String::from_utf8_lossy(&plot.stderr)
    );
    let names = written(&plot);
    assert_eq!(names.len(), 8, "{names:?}");
    assert!(!names.iter().any(|n| n.contains("zoom")), "{names:?}");
    for stem in [
        "hover_path",
        "hover_ff_1_hover",
        "hover_ff_2_approach",
        "hover_inputs",
    ] {
        check_figure(&dir.path().join("figures"), stem);
    }
    let stderr = String::from_utf8_lossy(&plot.stderr);
    assert!(
        stderr.contains("not drawn: impact windows: no impact in the log")
            && stderr.contains(
                "not drawn: wall-contact tracking: no wall-contact (VI) phase in the log"
            )
            && stderr.contains("not drawn: release window: no release in the log"),
        "{stderr}"
    );
    // No wall met: the path has no inset. No estimator: no estimate figure.
    let path = check_figure(&dir.path().join("figures"), "hover_path");
    assert!(!path.contains("wall region, zoomed"));
    assert!(!names.iter().any(|n| n.contains("estimate")), "{names:?}");
}

/// Pixels of `png` (a figure's file) in `colour`.
fn pixels_of(png: &Path, colour: [u8; 3]) -> usize {
    let image = image::open(png).unwrap().to_rgb8();
    image.pixels().filter(|p| p.0 == colour).count()
}

#[test]
fn the_paper_run_has_its_wall_inset_zoomed_windows_commands_and_slide_speed() {
    // The paper's Figs. 4-8 beside the run: the wall region zoomed in the path, a window around
    // each impact and the release, the commanded inputs and the wall's force, the slide speed.
    let dir = tempfile::tempdir().unwrap();
    let scenario = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/paper_dock_undock.toml"
    );
    let run = dfmav(&["run", scenario, "-o", "paper.mcap", "-q"], dir.path());
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let plot = dfmav(&["plot", "paper.mcap", "-o", "figures"], dir.path());
    assert!(
        plot.status.success(),
        "{}",
        String::from_utf8_lossy(&plot.stderr)
    );
    assert!(
        plot.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&plot.stderr)
    );
    let names = written(&plot);
    let figures = dir.path().join("figures");
    let zooms = [
        "paper_zoom_impact_1",
        "paper_zoom_impact_2",
        "paper_zoom_release_1",
    ];
    for stem in zooms {
        assert!(names.contains(&format!("{stem}.png")), "{names:?}");
    }
    let svgs: Vec<String> = zooms.iter().map(|s| check_figure(&figures, s)).collect();
    assert!(svgs[0].contains("impact 1 (elastic) at t = 15.061 s"));
    assert!(svgs[1].contains("impact 2 (inelastic) at t = 26.710 s"));
    // The release's window starts before the rotation and shows the flap at its limit.
    assert!(svgs[2].contains("rotate phase from ") && svgs[2].contains("limits +-28.6 deg"));
    assert!(svgs[2].contains("F_X + d_x (on the wall)"));
    // The inputs: the command in its own colour beside the applied input, the wall's force.
    let inputs = check_figure(&figures, "paper_inputs");
    assert!(inputs.contains("u_M (commanded)") && inputs.contains("u_F (commanded)"));
    assert!(inputs.contains("F_X + d_x (on the wall)"));
    let command = pixels_of(&figures.join("paper_inputs.png"), [0x00, 0xb4, 0xc8]);
    assert!(command > 300, "{command} pixels of the commanded inputs");
    let wall_force = pixels_of(&figures.join("paper_inputs.png"), [0x7b, 0x3f, 0xa0]);
    assert!(wall_force > 300, "{wall_force} pixels of the wall's force");
    // The contact figure: one labelling (the true state) and the slide speed with its unit.
    let vi = check_figure(&figures, "paper_vi");
    assert!(vi.contains("beta (true)") && vi.contains("theta (true)") && !vi.contains("measured"));
    assert!(
        vi.contains("slide speed: peak 0.") && vi.contains(" m/s, mean 0."),
        "{vi}"
    );
    // The path: the inset of the wall region with a sketch at the release and the docking.
    let path = check_figure(&figures, "paper_path");
    assert!(path.contains("wall region, zoomed"));
    assert!(path.contains("release") && path.contains("impact 2 (inelastic), slide"));
    let release = pixels_of(&figures.join("paper_path.png"), [0x7b, 0x3f, 0xa0]);
    assert!(release > 100, "{release} pixels of the release's sketch");
}

#[test]
fn a_cut_log_gives_the_figures_up_to_the_cut_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    run_log(dir.path(), "whole.mcap", "10.0");
    // Cut in the middle, as by SIGKILL: no summary, no termination, the impact lost.
    let whole = std::fs::read(dir.path().join("whole.mcap")).unwrap();
    std::fs::write(dir.path().join("cut.mcap"), &whole[..whole.len() / 2]).unwrap();
    let plot = dfmav(&["plot", "cut.mcap", "-o", "figures"], dir.path());
    assert!(
        plot.status.success(),
        "{}",
        String::from_utf8_lossy(&plot.stderr)
    );
    let names = written(&plot);
    assert!(names.contains(&"cut_path.png".to_owned()), "{names:?}");
    assert!(names.contains(&"cut_inputs.svg".to_owned()), "{names:?}");
    let svg = check_figure(&dir.path().join("figures"), "cut_inputs");
    assert!(
        svg.contains("log cut short at t = "),
        "the figure says where the log ends"
    );
    let path = check_figure(&dir.path().join("figures"), "cut_path");
    assert!(path.contains("last state"));
    let stderr = String::from_utf8_lossy(&plot.stderr);
    assert!(stderr.contains("not drawn: impact windows"), "{stderr}");
    // Its recovered rewrite gives the same figures, without the damage note.
    let recover = dfmav(
        &["log", "recover", "cut.mcap", "-o", "recovered.mcap"],
        dir.path(),
    );
    assert!(recover.status.success());
    let plot = dfmav(&["plot", "recovered.mcap", "-o", "figures"], dir.path());
    assert!(
        plot.status.success(),
        "{}",
        String::from_utf8_lossy(&plot.stderr)
    );
    let svg = check_figure(&dir.path().join("figures"), "recovered_inputs");
    assert!(!svg.contains("log cut short") && svg.contains("no termination logged"));
    // Not a log at all: refused with the reason.
    std::fs::write(dir.path().join("empty.mcap"), b"").unwrap();
    let empty = dfmav(&["plot", "empty.mcap", "-o", "figures"], dir.path());
    assert_eq!(empty.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&empty.stderr).contains("not an MCAP file"));
}

#[test]
fn a_failed_log_with_a_fault_at_every_tick_is_drawn_with_one_marker_per_fault() {
    // Regression: a fault raised at every tick gave a marker each, and the rows of their labels
    // crowded the panels out of the figure (a panic in the layout).
    let dir = tempfile::tempdir().unwrap();
    let scenario = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/envelope_approach.toml"
    );
    let run = dfmav(
        &[
            "run",
            scenario,
            "-o",
            "run.mcap",
            "-q",
            "--set",
            "run.duration=12.0",
            "--set",
            "controller.limits.speed=0.05",
        ],
        dir.path(),
    );
    assert_eq!(run.status.code(), Some(1));
    let plot = dfmav(&["plot", "run.failed.mcap", "-o", "figures"], dir.path());
    assert!(
        plot.status.success(),
        "{}",
        String::from_utf8_lossy(&plot.stderr)
    );
    let svg = check_figure(&dir.path().join("figures"), "run.failed_inputs");
    let faults = svg.matches("fault: invalid_measurement").count();
    assert_eq!(faults, 1, "one labelled marker for the repeated fault");
    assert!(svg.contains("from here)"));
}

/// `dfmav plot ARGS` that must end within 30 s (an axis that never finishes its ticks spins).
fn plot_bounded(args: &[&str], dir: &Path) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_dfmav"))
        .args(args)
        .current_dir(dir)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let start = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > std::time::Duration::from_secs(30) {
            let _ = child.kill();
            panic!("dfmav {args:?} still running after 30 s");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

#[test]
fn an_outcome_map_reads_inf_and_nan_and_refuses_values_it_cannot_draw() {
    // Issue 18, item 7 and 17: `sweep` writes `inf` and `NaN`; values near 1e308 made the
    // padding infinite and the axis loop for ever.
    let dir = tempfile::tempdir().unwrap();
    let header = "run,seed,a,b,status,docked_first_contact,first_contact\n";
    let rows = "0,1,0.1,0.2,ok,true,inelastic\n1,2,0.2,inf,ok,true,inelastic\n2,3,NaN,0.3,failed,false,elastic\n3,4,0.3,0.1,failed,false,none\n";
    std::fs::write(dir.path().join("r.csv"), format!("{header}{rows}")).unwrap();
    let out = plot_bounded(
        &["plot", "r.csv", "--x", "a", "--y", "b", "-o", "map"],
        dir.path(),
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("2 rows with a non-finite"), "{stderr}");
    assert!(dir.path().join("map").read_dir().unwrap().next().is_some());
    for extreme in ["1e308", "-1.7976931348623157e308", "1e301"] {
        let text =
            format!("{header}0,1,{extreme},0.2,ok,true,inelastic\n1,2,0.5,0.3,ok,true,inelastic\n");
        std::fs::write(dir.path().join("x.csv"), text).unwrap();
        let out = plot_bounded(
            &["plot", "x.csv", "--x", "a", "--y", "b", "-o", "xmap"],
            dir.path(),
        );
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{extreme}: {stderr}");
        assert!(stderr.contains("too large to draw"), "{extreme}: {stderr}");
    }
}

#[test]
fn the_rate_figure_draws_one_line_per_plan_and_leaves_out_what_it_cannot_place() {
    // Issue 19, section 5: the success rate against a factor, per plan.
    let dir = tempfile::tempdir().unwrap();
    let header = "run,seed,plan.builtin,wind.x,status\n";
    let mut rows = String::new();
    for k in 0..40 {
        let wind = -0.3 + 0.6 * f64::from(k) / 39.0;
        let (paper, robust) = (if wind < 0.0 { "failed" } else { "ok" }, "ok");
        rows.push_str(&format!("{},1,paper,{wind},{paper}\n", 2 * k));
        rows.push_str(&format!("{},1,robust,{wind},{robust}\n", 2 * k + 1));
    }
    rows.push_str("80,1,paper,NaN,ok\n");
    std::fs::write(dir.path().join("r.csv"), format!("{header}{rows}")).unwrap();
    let out = plot_bounded(
        &[
            "plot",
            "r.csv",
            "--rate",
            "wind.x",
            "--x-label",
            "wind, N",
            "-o",
            "f",
        ],
        dir.path(),
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("1 rows with a non-finite `wind.x`"),
        "{stderr}"
    );
    assert_eq!(
        written(&out),
        [
            "rate_wind_x_by_plan_builtin.png",
            "rate_wind_x_by_plan_builtin.svg"
        ]
    );
    let (width, height) = dfmav::plot::RATE_FIGURE_SIZE;
    let png = std::fs::read(dir.path().join("f/rate_wind_x_by_plan_builtin.png")).unwrap();
    assert_eq!(u32::from_be_bytes(png[16..20].try_into().unwrap()), width);
    assert_eq!(u32::from_be_bytes(png[20..24].try_into().unwrap()), height);
    let svg =
        std::fs::read_to_string(dir.path().join("f/rate_wind_x_by_plan_builtin.svg")).unwrap();
    // The legend counts each plan's runs: the paper plan fails for the 20 outward winds.
    assert!(svg.contains("paper: 20 / 40 = 50.0 %"), "{svg}");
    assert!(svg.contains("robust: 40 / 40 = 100.0 %"), "{svg}");
    assert!(svg.contains("wind, N"));
    // The outcome map's options are refused with --rate, and --by needs --rate.
    for args in [
        &[
            "plot", "r.csv", "--rate", "wind.x", "--y", "status", "-o", "g",
        ][..],
        &["plot", "r.csv", "--by", "plan.builtin", "-o", "g"][..],
        &["plot", "r.csv", "--rate", "nope", "-o", "g"][..],
    ] {
        let out = plot_bounded(args, dir.path());
        assert_eq!(out.status.code(), Some(2), "{args:?}");
    }
}

/// A run whose computer estimates its state (`[sensors] kind = "imu"`) gets the estimate
/// figure: the errors against the truth with the filter's +-3 sigma, the innovations, the
/// biases and the wall; a run without an estimator has none (above).
#[test]
fn an_estimating_run_has_its_estimate_figure() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/hover.toml");
    let run = dfmav(
        &[
            "run",
            scenario,
            "-o",
            "imu.mcap",
            "-q",
            "--set",
            "run.duration=3.0",
            "--set",
            "sensors.kind=\"imu\"",
        ],
        dir.path(),
    );
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let plot = dfmav(&["plot", "imu.mcap", "-o", "figures"], dir.path());
    assert!(
        plot.status.success(),
        "{}",
        String::from_utf8_lossy(&plot.stderr)
    );
    let names = written(&plot);
    assert!(names.contains(&"imu_estimate.png".to_owned()), "{names:?}");
    let svg = check_figure(&dir.path().join("figures"), "imu_estimate");
    for text in [
        "+-3 sigma (filter)",
        "x~, mm",
        "theta~, mrad",
        "fix innovations (",
        "gyro bias",
        "the wall the computer uses",
    ] {
        assert!(svg.contains(text), "{text}");
    }
    // The error line (red) and the sigma lines (grey) are drawn.
    let png = dir.path().join("figures/imu_estimate.png");
    assert!(pixels_of(&png, [0xc6, 0x28, 0x28]) > 2_000);
    assert!(pixels_of(&png, [0x70, 0x70, 0x70]) > 2_000);
}
