//! The C ABI from outside: the committed header is what the pinned cbindgen generates and it
//! compiles as C99, C11, C++11 and C++17 with warnings as errors; the C test of every exported
//! function and the examples run plain, under AddressSanitizer + UBSan and under valgrind; the
//! installed library builds a program with `cc app.c $(pkg-config --cflags --libs
//! talkinghead)` and the examples with CMake; and, through libloading, several heads in parallel threads give the same
//! results as one at a time.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

mod abi;
mod alpha;
mod examples;
mod header;
mod layers;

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
    std::fs::write(&app, include_str!("../c/app.c")).unwrap();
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
    let line = include_str!("../../../examples/c/dialogue.c")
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

mod dynamic;
