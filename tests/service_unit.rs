//! `deploy/foxhunt.service`, the systemd unit that runs `fly` at boot: checked by systemd's own
//! `systemd-analyze verify` (with this build's binary in place of /usr/local/bin/foxhunt), and for the
//! settings the field relies on.

use std::path::Path;
use std::process::Command;

const ANALYZE: &str = "/usr/bin/systemd-analyze";

#[test]
fn the_service_unit_is_valid_and_waits_for_the_pilot() {
    let unit = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("deploy/foxhunt.service"))
        .unwrap();
    let line = |key: &str| {
        unit.lines().find(|l| l.starts_with(&format!("{key}="))).map(|l| l[key.len() + 1..].to_string())
    };
    let start = line("ExecStart").expect("ExecStart");
    assert!(start.contains(" fly ") && start.contains("--config /etc/foxhunt/foxhunt.toml"), "{start}");
    assert!(start.contains("--wait-for-mode"), "the hunt must not start its clock at boot: {start}");
    assert_eq!(line("Restart").as_deref(), Some("always"));
    assert_eq!(line("StateDirectory").as_deref(), Some("foxhunt"), "journals in /var/lib/foxhunt");
    assert_eq!(line("WorkingDirectory").as_deref(), Some("/var/lib/foxhunt"), "runs/ under the state folder");
    assert_eq!(line("KillSignal").as_deref(), Some("SIGTERM"), "fly's stop: zero velocity, then let go");

    if !Path::new(ANALYZE).exists() {
        let note = format!("{ANALYZE} not found (apt-get install systemd; scripts/test.sh does)");
        assert!(std::env::var("CI").as_deref() != Ok("true"), "{note}");
        eprintln!("skipping the systemd check: {note}");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let here = unit.replace("/usr/local/bin/foxhunt", env!("CARGO_BIN_EXE_foxhunt"));
    let path = dir.path().join("foxhunt.service");
    std::fs::write(&path, here).unwrap();
    let out = Command::new(ANALYZE).arg("verify").arg(&path).output().unwrap();
    let says = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{says}");
    // verify only warns about unknown keys and misplaced settings: none may be there.
    let complaints: Vec<&str> = says.lines().filter(|l| l.contains("foxhunt.service")).collect();
    assert!(complaints.is_empty(), "{complaints:?}");
}
