//! The docs stay in step with the code and the contract: `docs/MODEL.md`'s
//! fixed sections with the project's `shared/MODEL.md` (beside the clone,
//! where CI and the developers have it), the table of input ranges with
//! `model::limits`.
use std::path::Path;

/// The contract's fixed sections (`../shared/MODEL.md`: the statics, cones
/// and bounds, PlanTrajectory, R1 with M1 and M2); the rest of
/// `docs/MODEL.md` is the project's to extend.
const FIXED: [&str; 5] = [
    "## Bodies and contacts",
    "## Variables (per knot k = 0..N)",
    "## Constraints at every knot",
    "## PlanTrajectory (trajectory optimisation)",
    "## Reference scenario R1 \"box-stick\"",
];

/// The text of the section under `heading` (up to the next `## `).
fn section<'a>(text: &'a str, heading: &str) -> Option<&'a str> {
    let start = text.find(&format!("{heading}\n"))?;
    let rest = &text[start + heading.len()..];
    Some(&text[start..start + heading.len() + rest.find("\n## ").unwrap_or(rest.len())])
}

#[test]
fn docs_model_md_keeps_the_contracts_fixed_sections() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let ours = std::fs::read_to_string(root.join("docs/MODEL.md")).expect("docs/MODEL.md");
    let shared = root.join("../shared/MODEL.md");
    // A clone without the project's shared folder has only the copy.
    let theirs = std::fs::read_to_string(&shared).ok();
    for heading in FIXED {
        let mine = section(&ours, heading);
        assert!(mine.is_some(), "docs/MODEL.md lacks {heading:?}");
        if let Some(t) = &theirs {
            assert_eq!(
                mine,
                section(t, heading),
                "docs/MODEL.md's {heading:?} differs from {}: copy it over",
                shared.display()
            );
        }
    }
    // The grasp term is the contract's; the extensions are marked as ours.
    assert!(ours.contains("W_S Σ_{k=1..N}"));
    assert!(ours.contains("## Extensions (the project's, not the contract's)"));
}

#[test]
fn the_section_reader_stops_at_the_next_heading() {
    let text = "# t\n## A\na\n## B\nb\n";
    assert_eq!(section(text, "## A"), Some("## A\na"));
    assert_eq!(section(text, "## B"), Some("## B\nb\n"));
    assert_eq!(section(text, "## C"), None);
}

#[test]
fn the_readme_table_of_input_ranges_is_the_code_s() {
    let readme =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/USAGE.md"))
            .expect("docs/USAGE.md");
    let block = readme
        .split("<!-- input-ranges -->\n")
        .nth(1)
        .and_then(|b| b.split("<!-- /input-ranges -->").next())
        .expect("docs/USAGE.md has the input-ranges block");
    // The header and separator rows, then one row per limit.
    let rows: String = block.lines().skip(2).map(|l| format!("{l}\n")).collect();
    assert_eq!(rows, tactool::model::limits::table());
}

#[test]
fn the_proto_states_the_same_ranges() {
    let proto = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("proto/tactool/v1/planner.proto"),
    )
    .expect("planner.proto");
    for l in tactool::model::limits::ALL {
        let line = format!("//   {} ({}): {}", l.what, l.fields, l.range());
        assert!(proto.contains(&line), "planner.proto lacks {line:?}");
    }
}

/// The systemd unit gives the server the descriptors its default
/// connection limit needs (512 connections and the 64 it keeps free):
/// without `LimitNOFILE` a robot PC's default of 1024 soft is close, and
/// some distributions' 256 would leave the limit at 192.
#[test]
fn the_systemd_unit_sets_a_descriptor_limit_above_the_connection_limit() {
    let unit = std::fs::read_to_string("deploy/systemd/tactool-planner.service").unwrap();
    let limit: u64 = unit
        .lines()
        .find_map(|l| l.strip_prefix("LimitNOFILE="))
        .and_then(|v| v.trim().parse().ok())
        .expect("LimitNOFILE=N in the unit");
    let conns = tactool::service::ConnLimits::default().max as u64;
    assert!(limit >= conns + 64, "LimitNOFILE={limit}");
}
