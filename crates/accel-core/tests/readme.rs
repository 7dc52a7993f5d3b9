//! The README's example is `examples/quickstart.rs` (which CI builds): the two must not
//! drift apart.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on failure

#[test]
fn the_readme_example_is_the_quickstart_example() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let readme = std::fs::read_to_string(root.join("../../README.md")).unwrap();
    let start = readme.find("```rust\n").expect("the README has a Rust example") + "```rust\n".len();
    let end = start + readme[start..].find("```").unwrap();
    let example = std::fs::read_to_string(root.join("examples/quickstart.rs")).unwrap();
    // The example file opens with its own doc lines; the code after them is the README's.
    let code: String =
        example.lines().skip_while(|l| l.starts_with("//!")).map(|l| format!("{l}\n")).collect();
    assert_eq!(&readme[start..end], code, "README.md and examples/quickstart.rs differ");
}
