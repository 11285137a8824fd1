//! The repository's copy of the mathematical contract stays in step with
//! the project's `shared/MODEL.md` (beside the clone, where CI and the
//! developers have it).
use std::path::Path;

#[test]
fn docs_model_md_is_the_shared_contract() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let ours = std::fs::read_to_string(root.join("docs/MODEL.md")).expect("docs/MODEL.md");
    let shared = root.join("../shared/MODEL.md");
    match std::fs::read_to_string(&shared) {
        Ok(theirs) => assert!(
            ours == theirs,
            "docs/MODEL.md differs from {}: copy it over",
            shared.display()
        ),
        // A clone without the project's shared folder has only the copy.
        Err(_) => assert!(ours.contains("## Reference scenario R1")),
    }
}

#[test]
fn the_readme_table_of_input_ranges_is_the_code_s() {
    let readme = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md"))
        .expect("README.md");
    let block = readme
        .split("<!-- input-ranges -->\n")
        .nth(1)
        .and_then(|b| b.split("<!-- /input-ranges -->").next())
        .expect("README has the input-ranges block");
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

/// The experiments kept as patches (`bench/*.patch`: the pads' torque in
/// the model and out of the plant, the integral action's clamp) still
/// apply to the tree: each hunk's context and removed lines are in its
/// file, in order, as `git apply` needs them, and `bench/PAPER.md`, their
/// record, says how to apply each.
#[test]
fn the_experiments_patches_still_apply() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let record = std::fs::read_to_string(root.join("bench/PAPER.md")).expect("bench/PAPER.md");
    let mut patches: Vec<_> = std::fs::read_dir(root.join("bench"))
        .expect("bench/")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "patch"))
        .collect();
    patches.sort();
    let names: Vec<_> = patches
        .iter()
        .filter_map(|p| p.file_name()?.to_str())
        .collect();
    assert_eq!(
        names,
        [
            "integral-clamp.patch",
            "pad-torque.patch",
            "plant-pad-torque.patch"
        ]
    );
    for (patch, name) in patches.iter().zip(names) {
        let text = std::fs::read_to_string(patch).expect("the patch");
        assert!(hunks_apply(root, &text) > 0, "{name}: no hunk");
        assert!(
            record.contains(&format!("git apply bench/{name}")),
            "bench/PAPER.md does not say how to apply {name}"
        );
    }
}

/// Checks each hunk of `patch` against the tree at `root`; how many.
fn hunks_apply(root: &Path, patch: &str) -> usize {
    let mut hunks = 0;
    for file in patch
        .split("\ndiff --git ")
        .filter(|f| !f.trim().is_empty())
    {
        let path = file
            .lines()
            .find_map(|l| l.strip_prefix("+++ b/"))
            .expect("a +++ line");
        let text = std::fs::read_to_string(root.join(path)).expect(path);
        for hunk in file.split("\n@@ ").skip(1) {
            let before: Vec<&str> = hunk
                .lines()
                .skip(1)
                .filter_map(|l| l.strip_prefix(' ').or_else(|| l.strip_prefix('-')))
                .collect();
            assert!(
                text.contains(&(before.join("\n") + "\n")),
                "{path}: the hunk at @@ {} no longer applies",
                hunk.lines().next().unwrap_or("")
            );
            hunks += 1;
        }
    }
    hunks
}
