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
