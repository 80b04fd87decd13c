//! Records the git commit the binary was built from (for the journal's header), when built from a
//! checkout with git at hand; otherwise nothing.

fn main() {
    println!("cargo:rerun-if-changed=.git/HEAD");
    println!("cargo:rerun-if-changed=.git/refs");
    let commit = std::process::Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| String::from_utf8(o.stdout).ok());
    if let Some(commit) = commit {
        println!("cargo:rustc-env=FOXHUNT_GIT_COMMIT={}", commit.trim());
    }
}
