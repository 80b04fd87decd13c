//! The `foxhunt sim` command line: bad options are clear errors naming the option, JSON has the
//! documented shape, and shards merge through the CLI.

use std::process::Command;

fn foxhunt(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_foxhunt")).args(args).output().expect("runs the binary")
}

#[test]
fn invalid_options_name_the_option() {
    for (args, option) in [
        (vec!["sim", "table", "--cone-width-deg", "200"], "cone-width-deg"),
        (vec!["sim", "table", "--cone-width-deg", "0"], "cone-width-deg"),
        (vec!["sim", "table", "--mistake-rate", "0.5"], "mistake-rate"),
        (vec!["sim", "table", "--area-m=-200"], "area-m"),
        (vec!["sim", "table", "--cell-m", "300"], "cell-m"),
        (vec!["sim", "table", "--rate-hz", "0"], "rate-hz"),
        (vec!["sim", "table", "--yaw-rates-deg-s=-10"], "yaw-rates-deg-s"),
        (vec!["sim", "sweep", "--cone-width-deg", "120,190"], "cone-width-deg"),
        (vec!["sim", "table", "--shard", "9/8"], "shard"),
        (vec!["sim", "compare", "--variant", "bad"], "variant"),
        (vec!["sim", "table", "--approach-nats=-1"], "approach-nats"),
        (vec!["sim", "compare", "--variant", "a=", "--offset-prior-sd-db", "nan"], "offset-prior-sd-db"),
        (vec!["sim", "compare", "--variant", "a=", "--geofence-margin-m=-5"], "geofence-margin-m"),
    ] {
        let out = foxhunt(&args);
        assert!(!out.status.success(), "{args:?} should fail");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(option), "{args:?}: error should name {option}: {err}");
        assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    }
}

#[test]
fn table_json_has_the_documented_shape() {
    let out =
        foxhunt(&["sim", "table", "--preset", "paper", "--trials", "4", "--seed", "3", "--format", "json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["seed"], 3);
    assert_eq!(v["trials"], 4);
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 5);
    let pairs: Vec<(String, String)> = rows
        .iter()
        .map(|r| (r["sensor"].as_str().unwrap().into(), r["policy"].as_str().unwrap().into()))
        .collect();
    assert!(
        pairs.contains(&("fov".into(), "greedy".into())) && pairs.contains(&("rfb".into(), "greedy".into()))
    );
    for r in rows {
        for key in
            ["mean_s", "stderr_s", "median_s", "p95_s", "capped", "trials", "hit_rate", "cred95_coverage"]
        {
            assert!(!r[key].is_null(), "row lacks {key}: {r}");
        }
    }
}

#[test]
fn compare_json_pairs_variants() {
    let out = foxhunt(&[
        "sim",
        "compare",
        "--preset",
        "paper",
        "--trials",
        "6",
        "--format",
        "json",
        "--variant",
        "paper=",
        "--variant",
        "yaw30=--yaw-rates-deg-s 0,10,30",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let variants = v["variants"].as_array().unwrap();
    assert_eq!(variants[0]["name"], "paper");
    assert_eq!(variants[0]["diff_s"], 0.0);
    assert_eq!(variants[1]["name"], "yaw30");
    for key in [
        "mean_s",
        "stderr_s",
        "diff_s",
        "diff_stderr_s",
        "hit_rate",
        "mean_max_norm",
        "cred95_coverage",
        "mean_error_m",
        "trials",
    ] {
        assert!(!variants[1][key].is_null(), "variant lacks {key}");
    }
}

#[test]
fn shards_merge_through_the_cli() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let common = [
        "sim",
        "sweep",
        "--preset",
        "paper",
        "--cone-width-deg",
        "120,180",
        "--trials",
        "6",
        "--seed",
        "4",
        "--format",
        "json",
    ];
    let whole = foxhunt(&common);
    assert!(whole.status.success());
    for k in ["1/2", "2/2"] {
        let mut args = common.to_vec();
        args.extend(["--shard", k, "--out", d]);
        assert!(foxhunt(&args).status.success());
    }
    let merged = foxhunt(&[
        "sim",
        "merge",
        "--format",
        "json",
        &format!("{d}/sweep-cone-shard1of2.json"),
        &format!("{d}/sweep-cone-shard2of2.json"),
    ]);
    assert!(merged.status.success(), "{}", String::from_utf8_lossy(&merged.stderr));
    let a: serde_json::Value = serde_json::from_slice(&whole.stdout).unwrap();
    let b: serde_json::Value = serde_json::from_slice(&merged.stdout).unwrap();
    assert_eq!(a["rows"], b["rows"]);
    // One shard alone is refused.
    let partial = foxhunt(&["sim", "merge", &format!("{d}/sweep-cone-shard1of2.json")]);
    assert!(!partial.status.success());
}
