//! The `talkinghead model` commands on model files: export, import, info and pose on .glb
//! files, and bad input (truncated or malformed .glb and .obj, mismatched blendshape topology,
//! unknown parameters in a mapping) giving an error that names the file, the place and the
//! problem, with exit status 1 and no panic. Also the CLI's hostile-input classes (a closed or
//! full stdout, sizes from a file past the bounds of docs/formats.md) and the check that a
//! user's clone needs nothing beside the repository.

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_talkinghead"))
}

fn tmp(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("model_files");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Runs the tool; returns (success, stderr).
fn run(args: &[&str]) -> (bool, String) {
    let out = bin().args(args).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(
        !err.contains("panicked"),
        "talkinghead {args:?} panicked:\n{err}"
    );
    assert!(
        out.status.success() || out.status.code() == Some(1),
        "{args:?}: {:?}\n{err}",
        out.status
    );
    (out.status.success(), err)
}

fn fails_with(args: &[&str], needles: &[&str]) {
    let (ok, err) = run(args);
    assert!(!ok, "talkinghead {args:?} should fail");
    for n in needles {
        assert!(
            err.contains(n),
            "talkinghead {args:?}: expected `{n}` in:\n{err}"
        );
    }
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn export_then_info_and_pose_read_the_glb() {
    let glb = tmp("default.glb");
    let (ok, err) = run(&["model", "export", "--out", s(&glb)]);
    assert!(ok, "{err}");
    let again = tmp("again.glb");
    let (ok, err) = run(&["model", "export", "--model", s(&glb), "--out", s(&again)]);
    assert!(ok, "{err}");
    assert_eq!(
        std::fs::read(&glb).unwrap(),
        std::fs::read(&again).unwrap(),
        "re-export differs"
    );
    let out = bin()
        .args(["model", "info", "--model", s(&glb)])
        .output()
        .unwrap();
    assert!(out.status.success());
    let info = String::from_utf8_lossy(&out.stdout);
    assert!(info.contains("jaw_open"));
    // The expression channels went through the file: listed with their group, and the joint
    // hierarchy (head, jaw, eyes, lids) with them.
    for name in talkinghead::model::EXPRESSION_PARAMETERS {
        assert!(
            info.lines()
                .any(|l| l.split_whitespace().take(2).eq([name, "expression"])),
            "model info lacks `{name}  expression`:\n{info}"
        );
    }
    assert!(info.contains("6 joints"), "{info}");
    let obj = tmp("default_open.obj");
    let (ok, err) = run(&[
        "model",
        "pose",
        "--model",
        s(&glb),
        "--set",
        "jaw_open=1",
        "--out",
        s(&obj),
    ]);
    assert!(ok, "{err}");
}

#[test]
fn malformed_model_files_name_the_file_and_the_place() {
    let glb = tmp("good.glb");
    assert!(run(&["model", "export", "--out", s(&glb)]).0);
    let bytes = std::fs::read(&glb).unwrap();
    let cut = tmp("cut.glb");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    fails_with(
        &["model", "info", "--model", s(&cut)],
        &["cut.glb", "GLB header", "truncated"],
    );
    let text = tmp("text.glb");
    std::fs::write(&text, "this is not a model file at all").unwrap();
    fails_with(
        &[
            "model",
            "pose",
            "--model",
            s(&text),
            "--out",
            s(&tmp("x.obj")),
        ],
        &["text.glb", "magic"],
    );
    fails_with(
        &["model", "info", "--model", s(&tmp("missing.glb"))],
        &["missing.glb"],
    );
}

const NEUTRAL: &str = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n";

#[test]
fn import_errors_name_the_file_and_the_problem() {
    let neutral = tmp("neutral.obj");
    std::fs::write(&neutral, NEUTRAL).unwrap();
    let dir = tmp("shapes");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("open.obj"), NEUTRAL.replace("v 1 1 0", "v 1 2 0")).unwrap();
    let mapping = tmp("mapping.json");
    std::fs::write(
        &mapping,
        r#"{"format":"talkinghead-blendshape-mapping","version":1,"map":{"jaw_open":[{"shape":"open"}]}}"#,
    )
    .unwrap();
    let out = tmp("imported.glb");
    let base = [
        "model",
        "import",
        "--neutral",
        s(&neutral),
        "--mapping",
        s(&mapping),
        "--out",
        s(&out),
        "--shapes",
    ];
    // Works, and poses.
    let mut args = base.to_vec();
    args.push(s(&dir));
    let (ok, err) = run(&args);
    assert!(ok, "{err}");
    assert!(err.contains("jaw_open"), "{err}");
    let (ok, err) = run(&[
        "model",
        "pose",
        "--model",
        s(&out),
        "--set",
        "jaw_open=1",
        "--out",
        s(&tmp("i.obj")),
    ]);
    assert!(ok, "{err}");
    assert!(std::fs::read_to_string(tmp("i.obj"))
        .unwrap()
        .contains("v 1.00000 2.00000 0.00000"));
    // Mismatched topology.
    let bad = tmp("bad_shape");
    std::fs::create_dir_all(&bad).unwrap();
    std::fs::write(bad.join("open.obj"), "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\n").unwrap();
    let mut args = base.to_vec();
    args.push(s(&bad));
    fails_with(&args, &["open.obj", "3 vertices", "has 4"]);
    // Malformed OBJ.
    let broken = tmp("broken.obj");
    std::fs::write(&broken, "v 0 0 0\nv 1 zero 0\n").unwrap();
    let mut args = base.to_vec();
    args[3] = s(&broken);
    args.push(s(&dir));
    fails_with(
        &args,
        &["broken.obj", "line 2", "`zero` is not a finite number"],
    );
    // Unknown parameter in the mapping.
    std::fs::write(
        &mapping,
        r#"{"format":"talkinghead-blendshape-mapping","version":1,"map":{"jaw_opn":[{"shape":"open"}]}}"#,
    )
    .unwrap();
    let mut args = base.to_vec();
    args.push(s(&dir));
    fails_with(
        &args,
        &[
            "mapping.json",
            "map.jaw_opn",
            "unknown parameter",
            "jaw_open",
        ],
    );
    // Malformed mapping JSON.
    std::fs::write(&mapping, "{\"format\": ").unwrap();
    fails_with(&args, &["mapping.json", "line 1"]);
}

#[test]
fn bad_settings_in_pose_are_clear_errors() {
    let out = tmp("bad.obj");
    fails_with(
        &["model", "pose", "--set", "jaw_opne=1", "--out", s(&out)],
        &[
            "unknown parameter `jaw_opne`",
            "jaw_open",
            "tongue_tip_advance",
        ],
    );
    for bad in ["jaw_open=NaN", "jaw_open=inf", "jaw_open=-inf"] {
        fails_with(
            &["model", "pose", "--set", bad, "--out", s(&out)],
            &["finite"],
        );
    }
    fails_with(
        &["model", "pose", "--set", "jaw_open", "--out", s(&out)],
        &["NAME=VALUE"],
    );
    fails_with(
        &["model", "pose", "--set", "jaw_open=wide", "--out", s(&out)],
        &["not a number"],
    );
    assert!(!out.exists(), "nothing is written on bad input");
    // A good pose writes one OBJ group per mesh.
    let good = tmp("open.obj");
    let (ok, err) = run(&[
        "model",
        "pose",
        "--set",
        "jaw_open=1",
        "--set",
        "lip_rounding=0.5",
        "--out",
        s(&good),
    ]);
    assert!(ok, "{err}");
    let text = std::fs::read_to_string(&good).unwrap();
    for g in [
        "g skin",
        "g cavity",
        "g upper_teeth",
        "g lower_teeth",
        "g tongue",
        "g eyes",
    ] {
        assert!(text.contains(g), "missing `{g}`");
    }
}

/// A user's clone has nothing beside it: no test, example, script, build file or document
/// names a path outside the repository (the development machine's data folder beside the
/// checkout, or its absolute paths), and the ICT FaceKit data the importer tests read is in the project.
#[test]
fn nothing_needs_a_path_outside_the_repository() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    // Built from pieces so that this file does not match itself.
    let needles = [
        format!("..{}shared", '/'),
        format!("{}work{}", '/', '/'),
        format!("shared{}data", '/'),
    ];
    let checked = [
        "rs", "sh", "c", "cpp", "h", "hpp", "txt", "cmake", "toml", "md", "mjs", "json", "in",
    ];
    let mut stack = vec![root.clone()];
    let (mut files, mut hits) = (0, Vec::new());
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let p = entry.unwrap().path();
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            if p.is_dir() {
                if !matches!(name.as_str(), "target" | ".git" | "third_party") {
                    stack.push(p);
                }
                continue;
            }
            let ext = p.extension().and_then(|e| e.to_str()).unwrap_or("");
            if !checked.contains(&ext) && !name.starts_with("run") {
                continue;
            }
            let Ok(text) = std::fs::read_to_string(&p) else {
                continue;
            };
            files += 1;
            for (i, line) in text.lines().enumerate() {
                if needles.iter().any(|n| line.contains(n.as_str())) {
                    hits.push(format!("{}:{}: {}", p.display(), i + 1, line.trim()));
                }
            }
        }
    }
    assert!(
        files > 100,
        "only {files} files checked under {}",
        root.display()
    );
    assert!(
        hits.is_empty(),
        "paths outside the repository:\n{}",
        hits.join("\n")
    );
    let ict = root.join("data/third_party/ict-facekit");
    for f in [
        "LICENSE",
        "SOURCE.md",
        "FaceXModel/generic_neutral_mesh.obj.xz",
    ] {
        assert!(
            ict.join(f).is_file(),
            "{} is missing",
            ict.join(f).display()
        );
    }
}

/// Runs the tool with stdout going to `stdout`; returns (exit code, stderr).
fn run_to(args: &[&str], stdout: std::process::Stdio) -> (Option<i32>, String) {
    let out = bin()
        .args(args)
        .stdout(stdout)
        .stderr(std::process::Stdio::piped())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!err.contains("panicked"), "{args:?} panicked:\n{err}");
    (out.status.code(), err)
}

/// Every command that prints to stdout ends quietly (status 0) when stdout is a pipe nobody
/// reads, and fails naming stdout when it is full (`/dev/full`); `--voice list` needs no TEXT
/// or `--out`.
#[test]
fn a_closed_or_full_stdout_is_not_a_panic() {
    let commands: [&[&str]; 4] = [
        &["model", "info"],
        &["say", "--voice", "list"],
        &["--help"],
        &["--version"],
    ];
    for args in commands {
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        let (code, err) = run_to(args, writer.into());
        assert_eq!(code, Some(0), "{args:?} into a closed pipe:\n{err}");
        assert!(err.is_empty(), "{args:?} into a closed pipe:\n{err}");
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap();
        let (code, err) = run_to(args, full.into());
        assert_eq!(code, Some(1), "{args:?} into /dev/full:\n{err}");
        assert!(
            err.contains("error: writing to stdout: No space left on device"),
            "{args:?}: {err}"
        );
    }
    let (code, err) = run_to(&["say", "--voice", "list"], std::process::Stdio::piped());
    assert_eq!(code, Some(0), "{err}");
    let (code, err) = run_to(&["say", "hej"], std::process::Stdio::null());
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("needs TEXT and --out"), "{err}");
}

/// Hostile sizes through the CLI end with an error naming the file, quickly, instead of
/// growing or rendering for days: a label file read from `/dev/zero`, a phone lasting 1e9 s,
/// a 1e300 ms phone, a track starting at 1e9 s, a WAV claiming a byte rate of 1, an
/// unknown voice, `--fps 0.0001`.
#[test]
fn hostile_sizes_through_the_cli_are_errors() {
    let t = std::time::Instant::now();
    let out = tmp("hostile.tsv");
    let o = s(&out);
    fails_with(
        &[
            "params",
            "--phonemes",
            "/dev/zero",
            "--label-format",
            "lab",
            "--out",
            o,
        ],
        &["/dev/zero", "longer than 256 MiB"],
    );
    let pho = tmp("long.pho");
    std::fs::write(&pho, "_ 50\na 1e12\n").unwrap();
    fails_with(
        &["params", "--phonemes", s(&pho), "--out", o],
        &["long.pho: line 2", "24 h"],
    );
    std::fs::write(&pho, "a 1e300\n").unwrap();
    fails_with(
        &["params", "--phonemes", s(&pho), "--out", o],
        &["long.pho: line 1", "24 h"],
    );
    let track = tmp("late.tsv");
    std::fs::write(&track, "time\tjaw_open\n1e9\t0.5\n").unwrap();
    let y4m = tmp("hostile.y4m");
    fails_with(
        &["render", "--track", s(&track), "--out", s(&y4m)],
        &["late.tsv: line 2", "24 h"],
    );
    let labels = tmp("ok.pho");
    std::fs::write(&labels, "_ 50\na 100\n_ 50\n").unwrap();
    let wav = tmp("byte-rate-1.wav");
    let mut b = b"RIFF\x2c\0\0\0WAVEfmt \x10\0\0\0\x01\0\x01\0\x80\x3e\0\0".to_vec();
    b.extend(1u32.to_le_bytes()); // byte rate 1 (16000 Hz × 2 bytes is 32000)
    b.extend(b"\x02\0\x10\0data\x08\0\0\0\0\0\0\0\0\0\0\0");
    std::fs::write(&wav, &b).unwrap();
    fails_with(
        &[
            "render",
            "--phonemes",
            s(&labels),
            "--audio",
            s(&wav),
            "--out",
            s(&y4m),
        ],
        &["byte-rate-1.wav", "byte rate 1,"],
    );
    fails_with(
        &[
            "render",
            "--phonemes",
            s(&labels),
            "--fps",
            "0.0001",
            "--out",
            s(&y4m),
        ],
        &["--fps 0.0001 must lie in [1, 1000]"],
    );
    fails_with(
        &["say", "--voice", "no-such-voice", "hej", "--out", s(&y4m)],
        &["no eSpeak NG voice `no-such-voice`"],
    );
    assert!(!y4m.exists(), "nothing is written on bad input");
    assert!(t.elapsed().as_secs() < 60, "took {:?}", t.elapsed());
}
