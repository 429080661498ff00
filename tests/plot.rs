//! `dfmav plot`: the outcome map of a small sweep is a PNG of the documented size (with text
//! drawn from the bundled font) and an SVG of the same size.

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
