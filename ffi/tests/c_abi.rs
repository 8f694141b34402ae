//! The C ABI from outside: the committed header is what the pinned cbindgen generates and it
//! compiles as C99, C11, C++11 and C++17 with warnings as errors; the C test of every exported
//! function and the examples run plain, under AddressSanitizer + UBSan and under valgrind; the
//! installed library builds a program with `cc app.c $(pkg-config --cflags --libs
//! talkinghead)` and the examples with CMake; and, through libloading, several heads in parallel threads give the same
//! results as one at a time.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

fn tmp(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("c_abi")
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

const LIB: &str = "libtalkinghead_ffi.so";

/// The folder holding the freshly built `libtalkinghead_ffi.so` and `.a`. The library is
/// also an rlib, so cargo builds it (all three crate types in one rustc run) before this
/// test, into this test's own `deps/` folder. Where it is missing there, a nested cargo builds
/// it into a target folder of its own (no wait on the lock the running cargo holds).
fn lib_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let exe = std::env::current_exe().unwrap();
        let deps = exe.parent().unwrap().to_path_buf();
        if deps.join(LIB).exists() && deps.join("libtalkinghead_ffi.a").exists() {
            return deps;
        }
        let profile = deps.parent().unwrap().to_path_buf();
        let nested = profile.join("ffi-nested");
        let status = Command::new(env!("CARGO"))
            .args([
                "build",
                "--release",
                "-p",
                "talkinghead-ffi",
                "--target-dir",
            ])
            .arg(&nested)
            .current_dir(root())
            .env_remove("CARGO_TARGET_DIR")
            .status()
            .unwrap();
        assert!(status.success(), "building the cdylib failed");
        nested.join("release")
    })
}

/// A folder where the built library also goes by its SONAME (`libtalkinghead.so.0.1`, set by
/// ffi/build.rs), which programs linked against it ask the loader for.
fn link_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("c_abi-lib");
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        for name in [LIB, env!("TALKINGHEAD_SONAME")] {
            std::os::unix::fs::symlink(lib_dir().join(LIB), d.join(name)).unwrap();
        }
        d
    })
}

struct Fixtures {
    model: PathBuf,
    mapping: PathBuf,
    track: PathBuf,
    labels: PathBuf,
    wav: PathBuf,
}

fn fixtures() -> &'static Fixtures {
    static F: OnceLock<Fixtures> = OnceLock::new();
    F.get_or_init(|| {
        let d = tmp("fixtures");
        let model = d.join("head.glb");
        talkinghead::model::file::write_glb(&talkinghead::Model::default_head(), &model).unwrap();
        let mapping = d.join("mapping.json");
        std::fs::write(&mapping, talkinghead::Mapping::default_mapping().to_json()).unwrap();
        let mut track =
            talkinghead::Track::new(vec!["jaw_open".into(), "lip_rounding".into()], 60.0, 0.0)
                .unwrap();
        for i in 0..60 {
            let x = i as f32 / 59.0;
            track.push_frame(&[0.2 + 0.6 * x, 0.5 * x]).unwrap();
        }
        let track_path = d.join("track.tsv");
        track.write(&track_path).unwrap();
        let wav = d.join("stereo.wav");
        let samples = [0.5f32, -0.25].repeat(1600);
        talkinghead::audio::Audio::new(16_000, 2, samples)
            .unwrap()
            .write(&wav, talkinghead::audio::WavFormat::Float32)
            .unwrap();
        Fixtures {
            wav,
            model,
            mapping,
            track: track_path,
            labels: root().join("runtime/tests/data/vcv/asa.pho"),
        }
    })
}

fn run(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap_or_else(|e| panic!("{cmd:?}: {e}"));
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        out.status.success(),
        "{cmd:?} failed ({}):\n{text}",
        out.status
    );
    text
}

#[derive(Clone, Copy, PartialEq)]
enum Mode {
    Plain,
    Sanitizers,
    Valgrind,
}

impl Mode {
    fn name(self) -> &'static str {
        match self {
            Mode::Plain => "plain",
            Mode::Sanitizers => "sanitizers",
            Mode::Valgrind => "valgrind",
        }
    }
}

/// Compiles C or C++ `sources` against the built library and this header into `dir/name`.
fn build(sources: &[PathBuf], dir: &Path, name: &str, mode: Mode) -> PathBuf {
    build_with(sources, dir, name, mode, &root().join("include"))
}

/// [`build`] with the header found in `include`. A dropped status is an error
/// (`-Werror=unused-result`, which TH_MUST_USE triggers).
fn build_with(sources: &[PathBuf], dir: &Path, name: &str, mode: Mode, include: &Path) -> PathBuf {
    let cpp = sources
        .iter()
        .any(|s| s.extension().is_some_and(|e| e == "cpp"));
    let exe = dir.join(name);
    let mut cmd = Command::new(if cpp { "c++" } else { "cc" });
    cmd.args([
        "-g",
        "-O1",
        "-Wall",
        "-Wextra",
        "-Werror",
        "-Werror=unused-result",
    ])
    .arg(if cpp { "-std=c++11" } else { "-std=c99" })
    .arg("-I")
    .arg(include)
    .args(sources)
    .arg("-o")
    .arg(&exe);
    if mode == Mode::Sanitizers {
        cmd.args([
            "-fsanitize=address,undefined",
            "-fno-sanitize-recover=all",
            "-fno-omit-frame-pointer",
        ]);
    }
    cmd.arg("-L")
        .arg(link_dir())
        .arg("-ltalkinghead_ffi")
        .arg(format!("-Wl,-rpath,{}", link_dir().display()))
        .arg("-lm");
    run(&mut cmd);
    exe
}

/// Runs `exe` with `args` in `mode`.
fn exec(exe: &Path, args: &[&std::ffi::OsStr], mode: Mode) -> String {
    let mut cmd = match mode {
        Mode::Valgrind => {
            let mut c = Command::new("valgrind");
            c.args([
                "--error-exitcode=1",
                "--leak-check=full",
                "--errors-for-leak-kinds=definite",
                "--quiet",
            ])
            .arg(exe);
            c
        }
        _ => Command::new(exe),
    };
    // Cargo's LD_LIBRARY_PATH (which wins over the rpath) may hold an older copy.
    cmd.args(args).env("LD_LIBRARY_PATH", link_dir());
    if mode == Mode::Sanitizers {
        cmd.env("ASAN_OPTIONS", "detect_leaks=1:verify_asan_link_order=0")
            .env("UBSAN_OPTIONS", "print_stacktrace=1:halt_on_error=1");
    }
    // The Vulkan loader unloads the driver at exit, and the leak checkers then count what the
    // driver's globals still pointed to as lost: keep the software driver loaded.
    let lavapipe = Path::new("/usr/lib/x86_64-linux-gnu/libvulkan_lvp.so");
    if mode != Mode::Plain && lavapipe.exists() {
        cmd.env("LD_PRELOAD", lavapipe);
    }
    run(&mut cmd)
}

fn abi_test(mode: Mode, render: bool) {
    abi_test_with(mode, render, &root().join("include"), "");
}

/// Builds ffi/tests/c/abi_test.c against the header in `include` and runs it on the fixtures.
fn abi_test_with(mode: Mode, render: bool, include: &Path, tag: &str) {
    let f = fixtures();
    let name = mode.name();
    let dir = tmp(&format!("abi-{name}{tag}"));
    let exe = build_with(
        &[root().join("ffi/tests/c/abi_test.c")],
        &dir,
        "abi_test",
        mode,
        include,
    );
    let mut args: Vec<&std::ffi::OsStr> = vec![
        f.model.as_os_str(),
        f.mapping.as_os_str(),
        f.track.as_os_str(),
        f.labels.as_os_str(),
        f.wav.as_os_str(),
        dir.as_os_str(),
    ];
    if render {
        args.push("render".as_ref());
    }
    let out = exec(&exe, &args, mode);
    assert!(out.contains("all checks passed"), "{out}");
}

/// The library (and so `libtalkinghead.so`) depends on neither the argument parser nor the
/// progress bars: those belong to the command-line tool's own crate (`cli/`).
#[test]
fn the_library_does_not_depend_on_the_cli_crates() {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    for package in ["talkinghead", "talkinghead-ffi"] {
        let out = Command::new(&cargo)
            .current_dir(&root)
            .args([
                "tree",
                "--offline",
                "-e",
                "normal",
                "--prefix",
                "none",
                "-p",
                package,
            ])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let tree = String::from_utf8_lossy(&out.stdout);
        assert!(tree.contains("wgpu"), "{tree}");
        for crate_name in ["clap ", "clap_builder ", "indicatif "] {
            assert!(
                !tree.lines().any(|l| l.starts_with(crate_name)),
                "{package} depends on {crate_name}"
            );
        }
    }
}

#[test]
fn abi_from_c_plain() {
    abi_test(Mode::Plain, true);
}

#[test]
fn abi_from_c_with_sanitizers() {
    abi_test(Mode::Sanitizers, true);
}

#[test]
fn abi_from_c_under_valgrind() {
    abi_test(Mode::Valgrind, true);
}

/// A program built against the first header (`ffi/tests/c/compat/talkinghead-0.1.0-abi1.h`,
/// the header of eb90a20: a 28-byte `th_render_options` and an 80-byte `th_dump_options`
/// holding it) runs against this library, rendering and dumping included: the old
/// `struct_size`s are read and the fields added since take their defaults.
#[test]
fn a_program_built_against_the_first_header_runs_against_this_library() {
    let include = tmp("compat-include");
    std::fs::copy(
        root().join("ffi/tests/c/compat/talkinghead-0.1.0-abi1.h"),
        include.join("talkinghead.h"),
    )
    .unwrap();
    // The sizes really are the first version's.
    let sizes = include.join("sizes.c");
    std::fs::write(
        &sizes,
        "#include \"talkinghead.h\"\n\
         _Static_assert(sizeof(th_render_options) == 28, \"render\");\n\
         _Static_assert(sizeof(th_dump_options) == 80, \"dump\");\n",
    )
    .unwrap();
    run(Command::new("cc")
        .args(["-std=c11", "-fsyntax-only", "-I"])
        .arg(&include)
        .arg(&sizes));
    abi_test_with(Mode::Plain, true, &include, "-v0.1.0");
}

/// TH_MUST_USE is on the status returns: dropping one is an error under
/// `-Werror=unused-result`, in C and in C++17; using it compiles.
#[test]
fn a_dropped_status_fails_to_compile_with_werror_unused_result() {
    let dir = tmp("must-use");
    for (compiler, std_, ext) in [("cc", "-std=c99", "c"), ("c++", "-std=c++17", "cpp")] {
        for (body, compiles) in [
            ("th_head_clear(h);", false),
            ("if (th_head_clear(h) != TH_STATUS_OK) return 1;", true),
        ] {
            let file = dir.join(format!("drop.{ext}"));
            std::fs::write(
                &file,
                format!("#include \"talkinghead.h\"\nint f(th_head *h);\nint f(th_head *h) {{ {body} return 0; }}\n"),
            )
            .unwrap();
            let out = Command::new(compiler)
                .args([std_, "-Werror=unused-result", "-c", "-o"])
                .arg(dir.join("drop.o"))
                .arg("-I")
                .arg(root().join("include"))
                .arg(&file)
                .output()
                .unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(
                out.status.success(),
                compiles,
                "{compiler} {std_} `{body}`: {err}"
            );
            if !compiles {
                assert!(err.contains("unused-result"), "{err}");
            }
        }
    }
}

/// The fields of a struct `name` in the header, as C expressions below `prefix` (`render.width`
/// for the render options inside the dump options).
fn header_fields(header: &str, name: &str, prefix: &str) -> Vec<String> {
    let start = header
        .find(&format!("typedef struct {name} {{"))
        .unwrap_or_else(|| panic!("no struct {name}"));
    let body = &header[start..];
    let body = &body[..body.find(&format!("}} {name};")).unwrap()];
    let mut fields = Vec::new();
    for line in body.lines().skip(1).map(str::trim) {
        let Some(decl) = line.strip_suffix(';') else {
            continue;
        };
        let mut words: Vec<&str> = decl.split_whitespace().collect();
        let field = words.pop().unwrap().trim_start_matches('*');
        match words
            .iter()
            .find(|w| w.starts_with("th_") && w.ends_with("_options"))
        {
            Some(inner) => {
                fields.extend(header_fields(header, inner, &format!("{prefix}{field}.")))
            }
            None => fields.push(format!("{prefix}{field}")),
        }
    }
    fields
}

/// Each `TH_…_OPTIONS_INIT` macro gives, field by field (every field the header declares,
/// nested ones too), what the library's `th_…_options_default()` returns; and those are the
/// library's own defaults (`render::tests` checks the render options against
/// `RenderSettings::default()`).
#[test]
fn init_macros_match_the_rust_defaults() {
    let header = std::fs::read_to_string(root().join("include/talkinghead.h")).unwrap();
    let mut c = String::from(
        "#include <stdio.h>\n#include \"talkinghead.h\"\nint main(void) {\n  int bad = 0, n = 0;\n",
    );
    let mut count = 0;
    for s in ["head", "render", "dump"] {
        let ty = format!("th_{s}_options");
        let macro_ = format!("TH_{}_OPTIONS_INIT", s.to_uppercase());
        c.push_str(&format!(
            "  {{\n    {ty} a = {macro_};\n    {ty} b = {ty}_default();\n"
        ));
        for f in header_fields(&header, &ty, "") {
            count += 1;
            c.push_str(&format!(
                "    n++;\n    if (a.{f} != b.{f}) {{ printf(\"{ty}.{f} differs\\n\"); bad++; }}\n"
            ));
        }
        c.push_str("  }\n");
    }
    c.push_str("  printf(\"%d fields, %d differ\\n\", n, bad);\n  return bad != 0;\n}\n");
    // 5 head fields, 8 render fields, and the dump's 7 besides its render's 8.
    assert_eq!(count, 5 + 8 + (7 + 8), "{c}");
    let dir = tmp("init-macros");
    let src = dir.join("init.c");
    std::fs::write(&src, &c).unwrap();
    let exe = build(&[src], &dir, "init", Mode::Plain);
    let out = exec(&exe, &[], Mode::Plain);
    assert!(out.contains(&format!("{count} fields, 0 differ")), "{out}");
}

fn generated_header() -> String {
    let crate_dir = root().join("ffi");
    let mut config = cbindgen::Config::from_file(crate_dir.join("cbindgen.toml")).unwrap();
    // The status enum comes from the one table in ffi/src/status.rs.
    let before = config.after_includes.take().unwrap_or_default();
    config.after_includes = Some(format!(
        "{before}\n{}",
        talkinghead_ffi::status::header_enum()
    ));
    let mut out = Vec::new();
    cbindgen::Builder::new()
        .with_crate(&crate_dir)
        .with_config(config)
        .generate()
        .expect("cbindgen failed")
        .write(&mut out);
    // Every call that returns a status is TH_MUST_USE.
    String::from_utf8(out)
        .unwrap()
        .replace("\nth_status th_", "\nTH_MUST_USE\nth_status th_")
}

#[test]
fn header_is_current() {
    let path = root().join("include/talkinghead.h");
    let generated = generated_header();
    if std::env::var_os("TALKINGHEAD_WRITE_HEADER").is_some() {
        std::fs::write(&path, &generated).unwrap();
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        committed == generated,
        "include/talkinghead.h is stale: run scripts/gen-header.sh and commit it"
    );
}

#[test]
fn header_compiles_as_c99_c11_cpp11_cpp17() {
    let dir = tmp("header");
    let body = r#"
#include "talkinghead.h"
int th_header_check(void);
int th_header_check(void) {
  th_head_options h = TH_HEAD_OPTIONS_INIT;
  th_render_options r = TH_RENDER_OPTIONS_INIT;
  th_dump_options d = TH_DUMP_OPTIONS_INIT;
  th_status s = TH_STATUS_OK;
  return (int)(h.struct_size + r.struct_size + d.struct_size) + (int)s + TH_ABI_VERSION + TH_VIEW_XRAY;
}
"#;
    let c = dir.join("check.c");
    std::fs::write(&c, body).unwrap();
    let cpp = dir.join("check.cpp");
    std::fs::write(&cpp, format!("#include \"talkinghead.hpp\"\n{body}")).unwrap();
    for (compiler, std_, file) in [
        ("cc", "-std=c99", &c),
        ("cc", "-std=c11", &c),
        ("c++", "-std=c++11", &cpp),
        ("c++", "-std=c++17", &cpp),
    ] {
        run(Command::new(compiler)
            .args([
                std_,
                "-Wall",
                "-Wextra",
                "-Werror",
                "-pedantic",
                "-fsyntax-only",
                "-I",
            ])
            .arg(root().join("include"))
            .arg(file));
    }
}

fn examples(mode: Mode) {
    let f = fixtures();
    let name = mode.name();
    let dir = tmp(&format!("examples-{name}"));
    let ex = root().join("examples");
    let params = build(&[ex.join("c/params.c")], &dir, "params", mode);
    let out = exec(&params, &[], mode);
    assert!(out.contains("jaw_open"), "{out}");
    let hello = build(&[ex.join("cpp/hello.cpp")], &dir, "hello", mode);
    let out = exec(&hello, &[], mode);
    assert!(out.contains("lip_aperture_mm"), "{out}");
    let dialogue = build(&[ex.join("c/dialogue.c")], &dir, "dialogue", mode);
    let y4m = dir.join("dialogue.y4m");
    let render = mode != Mode::Valgrind;
    let mut args: Vec<&std::ffi::OsStr> = vec![f.labels.as_os_str(), y4m.as_os_str()];
    if !render {
        args.push("--no-render".as_ref());
    }
    let out = exec(&dialogue, &args, mode);
    assert!(out.contains("frames"), "{out}");
    if render {
        let bytes = std::fs::read(&y4m).unwrap();
        assert!(
            bytes.starts_with(b"YUV4MPEG2 W160 H120 F60:1"),
            "{:?}",
            &bytes[..40.min(bytes.len())]
        );
        // 0.7 s of labels at 60 Hz: 42 frames of 160×120 4:2:0 (each after a 6-byte FRAME line).
        let frame = 6 + 160 * 120 * 3 / 2;
        let header = bytes.iter().position(|&b| b == b'\n').unwrap() + 1;
        assert_eq!((bytes.len() - header) % frame, 0);
        assert_eq!((bytes.len() - header) / frame, 42);
        // eSpeak NG through the library: the Y4M covers the WAV at 60 Hz.
        let said = dir.join("said.y4m");
        let out = exec(&dialogue, &["a papa".as_ref(), said.as_os_str()], mode);
        assert!(out.contains("frames"), "{out}");
        let wav = talkinghead::audio::Audio::read(&dir.join("said.y4m.wav")).unwrap();
        let frames = (std::fs::read(&said).unwrap().len() - header) / frame;
        let expect = (wav.duration() * 60.0 - 1e-9).ceil() as usize;
        assert!(
            wav.duration() > 0.3 && frames == expect,
            "{frames} frames, {} s",
            wav.duration()
        );
    }
}

#[test]
fn examples_plain() {
    examples(Mode::Plain);
}

#[test]
fn examples_with_sanitizers() {
    examples(Mode::Sanitizers);
}

#[test]
fn examples_under_valgrind() {
    examples(Mode::Valgrind);
}

#[test]
fn installed_library_builds_with_pkg_config() {
    let dir = tmp("install");
    let prefix = dir.join("prefix");
    run(Command::new("sh")
        .arg(root().join("scripts/install-lib.sh"))
        .arg(&prefix)
        .env("TALKINGHEAD_LIB_DIR", lib_dir()));
    let soname = env!("TALKINGHEAD_SONAME");
    let real = format!("lib/libtalkinghead.so.{}", env!("CARGO_PKG_VERSION"));
    for p in [
        real.as_str(),
        &format!("lib/{soname}"),
        "lib/libtalkinghead.so",
        "lib/libtalkinghead.a",
        "include/talkinghead.h",
        "include/talkinghead.hpp",
        "lib/pkgconfig/talkinghead.pc",
        "lib/pkgconfig/talkinghead-static.pc",
        "lib/cmake/talkinghead/talkingheadConfig.cmake",
        "lib/cmake/talkinghead/talkingheadConfigVersion.cmake",
    ] {
        assert!(prefix.join(p).exists(), "{p} was not installed");
    }
    // The shared library carries its SONAME; the links point at the versioned file.
    let dynamic = run(Command::new("readelf").arg("-d").arg(prefix.join(&real)));
    assert!(
        dynamic.contains(&format!("Library soname: [{soname}]")),
        "{dynamic}"
    );
    assert_eq!(
        std::fs::canonicalize(prefix.join("lib/libtalkinghead.so")).unwrap(),
        std::fs::canonicalize(prefix.join(&real)).unwrap()
    );
    let pc = |args: &str| {
        run(Command::new("sh")
            .arg("-c")
            .arg(format!("pkg-config {args}"))
            .env("PKG_CONFIG_PATH", prefix.join("lib/pkgconfig")))
    };
    assert!(pc("--static --libs talkinghead").contains("-lasound"));
    // The program of docs/c-api.md.
    let app = dir.join("app.c");
    std::fs::write(&app, include_str!("c/app.c")).unwrap();
    run(Command::new("sh")
        .arg("-c")
        .arg("cc app.c $(pkg-config --cflags --libs talkinghead) -o app")
        .current_dir(&dir)
        .env("PKG_CONFIG_PATH", prefix.join("lib/pkgconfig")));
    let out = run(Command::new(dir.join("app")).env_remove("LD_LIBRARY_PATH"));
    assert!(out.contains("jaw_open"), "{out}");
    let needed = run(Command::new("readelf").arg("-d").arg(dir.join("app")));
    assert!(
        needed.contains(&format!("Shared library: [{soname}]")),
        "{needed}"
    );
    // Static: the archive, with what it needs (ALSA among it), and no libtalkinghead.so.
    run(Command::new("sh")
        .arg("-c")
        .arg("cc app.c $(pkg-config --static --cflags --libs talkinghead-static) -o app_static")
        .current_dir(&dir)
        .env("PKG_CONFIG_PATH", prefix.join("lib/pkgconfig")));
    let needed = run(Command::new("readelf")
        .arg("-d")
        .arg(dir.join("app_static")));
    assert!(!needed.contains("libtalkinghead"), "{needed}");
    let out = run(Command::new(dir.join("app_static")).env_remove("LD_LIBRARY_PATH"));
    assert!(out.contains("jaw_open"), "{out}");
    // examples/c/dialogue.c builds with the line its header documents.
    let line = include_str!("../../examples/c/dialogue.c")
        .lines()
        .find_map(|l| l.trim().strip_prefix("* Build: "))
        .unwrap()
        .trim_end_matches("*/")
        .trim()
        .to_string();
    std::fs::copy(root().join("examples/c/dialogue.c"), dir.join("dialogue.c")).unwrap();
    run(Command::new("sh")
        .arg("-c")
        .arg(&line)
        .current_dir(&dir)
        .env("PKG_CONFIG_PATH", prefix.join("lib/pkgconfig")));
    // find_package(talkinghead): the shared and the static target.
    // Configures and builds the CMake project `source` in `build` with the installation.
    let cmake = |source: &str, build: &Path| {
        run(Command::new("cmake")
            .arg("-S")
            .arg(root().join(source))
            .arg("-B")
            .arg(build)
            .arg(format!("-DCMAKE_PREFIX_PATH={}", prefix.display()))
            .env("PKG_CONFIG_PATH", prefix.join("lib/pkgconfig")));
        run(Command::new("cmake").arg("--build").arg(build));
    };
    let fp = dir.join("find-package");
    cmake("examples/find-package", &fp);
    for exe in ["params", "params_static"] {
        let out = run(Command::new(fp.join(exe)).env_remove("LD_LIBRARY_PATH"));
        assert!(out.contains("jaw_bone_deg"), "{exe}: {out}");
    }
    let needed = run(Command::new("readelf")
        .arg("-d")
        .arg(fp.join("params_static")));
    assert!(!needed.contains("libtalkinghead"), "{needed}");
    // examples/CMakeLists.txt builds the examples against the same installation.
    let build = dir.join("cmake-build");
    cmake("examples", &build);
    let out = run(Command::new(build.join("params")).env_remove("LD_LIBRARY_PATH"));
    assert!(out.contains("jaw_bone_deg"), "{out}");
    let out = run(Command::new(build.join("hello")).env_remove("LD_LIBRARY_PATH"));
    assert!(out.contains("lip_aperture_mm"), "{out}");
}

mod dynamic {
    //! Loading the built cdylib with libloading and calling it.
    use super::*;
    use libloading::{Library, Symbol};
    use std::ffi::{c_char, CStr};

    type Status = u32;
    type HeadPtr = *mut std::ffi::c_void;

    fn lib() -> &'static Library {
        static L: OnceLock<Library> = OnceLock::new();
        // SAFETY: loading our own library, whose initialisers have no preconditions.
        L.get_or_init(|| unsafe { Library::new(lib_dir().join(LIB)).unwrap() })
    }

    macro_rules! sym {
        ($name:literal, $ty:ty) => {{
            // SAFETY: the signature is the one in talkinghead.h.
            let s: Symbol<$ty> = unsafe { lib().get($name).unwrap() };
            s
        }};
    }

    fn version() -> String {
        let f = sym!(b"th_version", unsafe extern "C" fn() -> *const c_char);
        // SAFETY: a static NUL-terminated string.
        unsafe { CStr::from_ptr(f()) }.to_str().unwrap().to_string()
    }

    #[test]
    fn version_and_status_names() {
        assert_eq!(version(), env!("CARGO_PKG_VERSION"));
        let abi = sym!(b"th_abi_version", unsafe extern "C" fn() -> u32);
        // SAFETY: no arguments.
        assert_eq!(unsafe { abi() }, 1);
        let s = sym!(b"th_status_str", unsafe extern "C" fn(u32) -> *const c_char);
        // SAFETY: any value is accepted; the result is static.
        let name = unsafe { CStr::from_ptr(s(301)) };
        assert_eq!(name.to_str().unwrap(), "TH_STATUS_NO_RENDERER");
    }

    /// Creates a head, pushes an utterance, and returns its parameters, measures and the
    /// tongue mesh's positions at 40 times.
    fn utterance(seed: usize) -> Vec<f32> {
        let new = sym!(
            b"th_head_new",
            unsafe extern "C" fn(u32, *const u8, *mut HeadPtr) -> Status
        );
        let free = sym!(b"th_head_free", unsafe extern "C" fn(HeadPtr));
        let push = sym!(
            b"th_head_push_phoneme",
            unsafe extern "C" fn(HeadPtr, *const c_char, usize, f64, f64) -> Status
        );
        let count = sym!(
            b"th_head_parameter_count",
            unsafe extern "C" fn(HeadPtr, *mut usize) -> Status
        );
        let eval = sym!(
            b"th_head_eval_params",
            unsafe extern "C" fn(HeadPtr, f64, *mut f32, usize) -> Status
        );
        let measures = sym!(
            b"th_head_eval_measures",
            unsafe extern "C" fn(HeadPtr, f64, *mut f32, usize) -> Status
        );
        let info = sym!(
            b"th_head_mesh_info",
            unsafe extern "C" fn(
                HeadPtr,
                usize,
                *mut c_char,
                usize,
                *mut usize,
                *mut usize,
                *mut usize,
            ) -> Status
        );
        let positions = sym!(
            b"th_head_mesh_positions",
            unsafe extern "C" fn(HeadPtr, usize, f64, *mut f32, usize) -> Status
        );
        let phones = ["a", "p", "i", "s", "u", "t", "ɑ", "m", "e", "k"];
        let mut out = Vec::new();
        // SAFETY: the calls follow talkinghead.h; every buffer is as long as its length says.
        unsafe {
            let mut h: HeadPtr = std::ptr::null_mut();
            assert_eq!(new(1, std::ptr::null(), &mut h), 0);
            for i in 0..30 {
                let p = phones[(i * 7 + seed) % phones.len()];
                assert_eq!(push(h, p.as_ptr().cast(), p.len(), i as f64 * 0.1, 0.1), 0);
            }
            let mut n = 0;
            assert_eq!(count(h, &mut n), 0);
            let (mut v, mut t) = (0usize, 0usize);
            let mesh = 3;
            assert_eq!(
                info(
                    h,
                    mesh,
                    std::ptr::null_mut(),
                    0,
                    std::ptr::null_mut(),
                    &mut v,
                    &mut t
                ),
                0
            );
            let mut y = vec![0.0f32; n];
            let mut m = vec![0.0f32; 7];
            let mut pos = vec![0.0f32; 3 * v];
            for k in 0..40 {
                let time = k as f64 * 0.07;
                assert_eq!(eval(h, time, y.as_mut_ptr(), n), 0);
                assert_eq!(measures(h, time, m.as_mut_ptr(), 7), 0);
                assert_eq!(positions(h, mesh, time, pos.as_mut_ptr(), pos.len()), 0);
                out.extend_from_slice(&y);
                out.extend_from_slice(&m);
                out.extend_from_slice(&pos);
            }
            free(h);
        }
        out
    }

    #[test]
    fn heads_in_parallel_threads_match_one_at_a_time() {
        let sequential: Vec<Vec<f32>> = (0..4).map(utterance).collect();
        let parallel: Vec<Vec<f32>> = std::thread::scope(|s| {
            let handles: Vec<_> = (0..4).map(|i| s.spawn(move || utterance(i))).collect();
            handles.into_iter().map(|h| h.join().unwrap()).collect()
        });
        for (i, (a, b)) in sequential.iter().zip(&parallel).enumerate() {
            assert_eq!(a.len(), b.len());
            let same = a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
            assert!(
                same,
                "head {i} differs between parallel and sequential runs"
            );
        }
        assert_ne!(
            sequential[0], sequential[1],
            "different utterances give different results"
        );
    }

    #[test]
    fn errors_through_the_loaded_library() {
        let new = sym!(
            b"th_head_new",
            unsafe extern "C" fn(u32, *const u8, *mut HeadPtr) -> Status
        );
        let msg = sym!(
            b"th_last_error_message",
            unsafe extern "C" fn(*mut c_char, usize, *mut usize) -> Status
        );
        let mut buf = [0 as c_char; 256];
        let mut need = 0usize;
        // SAFETY: arguments as in talkinghead.h.
        unsafe {
            let mut h: HeadPtr = std::ptr::null_mut();
            assert_eq!(new(99, std::ptr::null(), &mut h), 8);
            assert!(h.is_null());
            assert_eq!(msg(buf.as_mut_ptr(), buf.len(), &mut need), 0);
            let text = CStr::from_ptr(buf.as_ptr()).to_str().unwrap();
            assert!(text.contains("ABI version 99"), "{text}");
            assert_eq!(need, text.len() + 1);
        }
    }
}

/// Layers and a callback source from C (the closure constraint applied after the layers), and
/// a track with an offset dumped through `th_head_dump`: the same frame count (the track's own
/// length at its rate: `start + frames / rate`) and bit-identical frames to the library's
/// `Head::dump` of the same input, which `cli/tests/render.rs` checks against the CLI's
/// `render --track … --layer …` (so the C ABI and the CLI agree).
#[test]
fn layers_and_callback_sources_from_c_and_the_dump_equals_the_librarys() {
    let dir = tmp("layers");
    let exe = build(
        &[root().join("ffi/tests/c/layer_test.c")],
        &dir,
        "layer_test",
        Mode::Plain,
    );
    // A 20-frame track at 25 fps: 20 frames at 25 fps (the old `(len - 1) / rate` gave 19).
    let mut track =
        talkinghead::Track::new(vec!["jaw_open".into(), "lip_rounding".into()], 25.0, 0.0).unwrap();
    for i in 0..20 {
        track.push_frame(&[i as f32 / 19.0, 0.2]).unwrap();
    }
    let tsv = dir.join("track.tsv");
    track.write(&tsv).unwrap();
    let from_c = dir.join("c.rgba");
    // Under AddressSanitizer + UBSan first (the callback crosses the boundary both ways).
    let checked = build(
        &[root().join("ffi/tests/c/layer_test.c")],
        &dir,
        "layer_test_asan",
        Mode::Sanitizers,
    );
    let out = exec(
        &checked,
        &[tsv.as_os_str(), from_c.as_os_str()],
        Mode::Sanitizers,
    );
    assert!(out.contains("frames 20"), "{out}");
    let out = exec(&exe, &[tsv.as_os_str(), from_c.as_os_str()], Mode::Plain);
    assert!(out.contains("frames 20"), "{out}");
    let mut head = talkinghead::Head::new(talkinghead::Model::default_head()).unwrap();
    head.load_track(&tsv).unwrap();
    head.set_source(talkinghead::Source::Track).unwrap();
    let offset = talkinghead::pipeline::Offset::new(
        "round",
        head.model(),
        &[("lip_rounding", 0.3)],
        talkinghead::pipeline::Envelope::ALWAYS,
    )
    .unwrap();
    head.push_layer(Box::new(offset)).unwrap();
    let from_rust = dir.join("rust.rgba");
    let stats = head
        .dump(settings_plain(), 25.0, None, &from_rust, None)
        .unwrap();
    assert_eq!(stats.frames, 20);
    let (a, b) = (
        std::fs::read(&from_c).unwrap(),
        std::fs::read(&from_rust).unwrap(),
    );
    assert_eq!(a.len(), 20 * 48 * 32 * 4);
    assert!(a == b, "the C ABI's frames differ from the library's");
    // The offset shows: without it the frames differ.
    head.clear_layers();
    let plain = dir.join("plain.rgba");
    head.dump(settings_plain(), 25.0, None, &plain, None)
        .unwrap();
    assert!(
        std::fs::read(&plain).unwrap() != a,
        "the layer changed nothing"
    );
}

fn settings_plain() -> talkinghead::render::RenderSettings {
    talkinghead::render::RenderSettings {
        width: 48,
        height: 32,
        samples: 1,
        ..Default::default()
    }
}
