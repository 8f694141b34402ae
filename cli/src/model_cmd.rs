//! `talkinghead model …`: info, export, import, pose.

use std::path::{Path, PathBuf};

use crate::stdout::out;
use clap::Subcommand;

use talkinghead::model::import::surfaces::to_glb_with_surfaces;
use talkinghead::model::import::{
    import_files, import_gltf_file, load_model_file, sample, BlendshapeMapping, ImportOptions,
    MeshLayout,
};

/// Writes `model` (with its textures) to `path` as a `.glb` file.
fn write_glb(model: &Model, path: &Path) -> Result<()> {
    let bytes = to_glb_with_surfaces(model)?;
    std::fs::write(path, bytes).map_err(|e| Error::io(path, e))
}
use talkinghead::model::obj::pose_to_obj;
use talkinghead::pipeline::output::write_atomically;
use talkinghead::pipeline::refuse_overwrite;
use talkinghead::{Error, Model, Result};

/// `model` subcommands.
#[derive(Subcommand)]
pub enum ModelCmd {
    /// List the parameters (with ranges), the meshes (vertex and triangle counts) and the tongue volume.
    Info {
        /// A model file (.glb); the built-in head when omitted.
        #[arg(long)]
        model: Option<PathBuf>,
    },
    /// Write a model (the built-in head, or --model) as a glTF 2.0 binary file (.glb).
    Export {
        /// Output file (.glb).
        #[arg(long)]
        out: PathBuf,
        /// A model file (.glb) to re-export; the built-in head when omitted.
        #[arg(long)]
        model: Option<PathBuf>,
    },
    /// Import a head into a .glb: a glTF 2.0 / VRM avatar with ARKit-named morph targets
    /// (--avatar), or an OBJ neutral mesh and blendshape OBJs of the same topology.
    Import {
        /// A glTF 2.0 or VRM avatar (.glb, .gltf, .vrm) with ARKit-named morph targets (or
        /// VRM blend-shape groups / expressions); its textures are kept. The avatar can also
        /// be given directly as --model (imported through the ARKit mapping).
        #[arg(long, conflicts_with_all = ["neutral", "shapes", "layout"], required_unless_present = "neutral")]
        avatar: Option<PathBuf>,
        /// The neutral mesh (.obj or .obj.xz).
        #[arg(long, requires = "shapes")]
        neutral: Option<PathBuf>,
        /// Blendshape OBJs, or directories of them; a blendshape's name is its file name
        /// without .obj/.obj.xz.
        #[arg(long, num_args = 1..)]
        shapes: Vec<PathBuf>,
        /// Mapping from blendshape names to parameters (JSON); the shipped ARKit mapping
        /// (data/arkit-mapping.json) when omitted.
        #[arg(long)]
        mapping: Option<PathBuf>,
        /// The OBJ's material library (.mtl) whose map_Kd textures go onto the meshes; the
        /// `mtllib` the neutral OBJ names, beside it, when omitted (and present).
        #[arg(long, conflicts_with = "avatar")]
        mtl: Option<PathBuf>,
        /// Mesh layout (JSON: face/vertex ranges, landmarks, regions); split by OBJ groups when
        /// omitted. data/ict-facekit-layout.json is the one for ICT FaceKit.
        #[arg(long)]
        layout: Option<PathBuf>,
        /// Millimetres per OBJ unit (10 for centimetres, as ICT FaceKit), or per glTF unit
        /// (1000 when omitted: glTF's metres).
        #[arg(long)]
        scale: Option<f32>,
        /// Model name.
        #[arg(long, default_value = "imported head")]
        name: String,
        /// Output file (.glb).
        #[arg(long)]
        out: PathBuf,
    },
    /// Write the sample avatar (the default head as a plain glTF with ARKit morph targets and
    /// a generated checker skin texture; generated, free to use) to try `--model` and
    /// `model import --avatar` with.
    SampleAvatar {
        /// Output file (.glb).
        #[arg(long)]
        out: PathBuf,
    },
    /// Write the deformed meshes as OBJ, one group per mesh.
    Pose {
        /// A model file (.glb); the built-in head when omitted.
        #[arg(long)]
        model: Option<PathBuf>,
        /// A parameter value, NAME=VALUE; repeatable.
        #[arg(long = "set", value_name = "NAME=VALUE")]
        set: Vec<String>,
        /// Output OBJ file.
        #[arg(long)]
        out: PathBuf,
    },
}

/// Loads the model file `path` (a talkinghead .glb, or a glTF/VRM avatar imported through the
/// ARKit mapping, with a summary on stderr), or builds the default head.
pub fn load_model(path: Option<&PathBuf>) -> Result<Model> {
    match path {
        None => Ok(Model::default_head()),
        Some(p) => {
            let (model, report) = load_model_file(p)?;
            if let Some(r) = report {
                eprintln!(
                    "{}: imported as an avatar through the ARKit mapping: {} meshes, {} shapes used; parameters that move nothing: {}",
                    p.display(),
                    r.meshes.len(),
                    r.shapes_used.len(),
                    if r.undriven.is_empty() { "none".to_string() } else { r.undriven.join(", ") }
                );
            }
            Ok(model)
        }
    }
}

/// Runs a `model` subcommand.
pub fn run(cmd: ModelCmd) -> Result<()> {
    match cmd {
        ModelCmd::Info { model } => {
            let model = load_model(model.as_ref())?;
            out!("{}", info_text(&model));
            Ok(())
        }
        ModelCmd::Export { out, model } => {
            refuse_overwrite(
                &out,
                &model.iter().map(PathBuf::as_path).collect::<Vec<_>>(),
            )?;
            let model = load_model(model.as_ref())?;
            write_atomically(&out, |p| write_glb(&model, p))?;
            eprintln!(
                "wrote {} ({} meshes, {} vertices, {} morph targets, {} joints)",
                out.display(),
                model.meshes.len(),
                model.vertex_count(),
                model.displacements.len(),
                model.joints.len()
            );
            Ok(())
        }
        ModelCmd::SampleAvatar { out } => {
            refuse_overwrite(&out, &[])?;
            let bytes = sample::sample_avatar_glb()?;
            write_atomically(&out, |p| {
                std::fs::write(p, &bytes).map_err(|e| Error::io(p, e))
            })?;
            eprintln!("wrote {} ({} bytes)", out.display(), bytes.len());
            Ok(())
        }
        ModelCmd::Import {
            avatar: Some(avatar),
            mapping,
            scale,
            name,
            out,
            ..
        } => {
            let inputs: Vec<&Path> = std::iter::once(avatar.as_path())
                .chain(mapping.iter().map(PathBuf::as_path))
                .collect();
            refuse_overwrite(&out, &inputs)?;
            let mapping = match mapping {
                Some(p) => BlendshapeMapping::read(&p)?,
                None => BlendshapeMapping::arkit(),
            };
            let options = ImportOptions {
                name,
                scale: scale.unwrap_or(1000.0),
                ..ImportOptions::gltf()
            };
            let (model, report) = import_gltf_file(&avatar, &mapping, &options)?;
            write_atomically(&out, |p| write_glb(&model, p))?;
            eprint!("{report}");

            eprintln!("wrote {}", out.display());
            Ok(())
        }
        ModelCmd::Import {
            neutral,
            shapes,
            mapping,
            layout,
            mtl,
            scale,
            name,
            out,
            ..
        } => {
            let Some(neutral) = neutral else {
                return Err(Error::Invalid(
                    "model import needs --avatar FILE or --neutral FILE --shapes …".into(),
                ));
            };
            let scale = scale.unwrap_or(1.0);
            let mut inputs: Vec<&Path> = vec![&neutral];
            inputs.extend(shapes.iter().map(PathBuf::as_path));
            inputs.extend(mapping.iter().chain(layout.iter()).map(PathBuf::as_path));
            refuse_overwrite(&out, &inputs)?;
            let mapping = match mapping {
                Some(p) => BlendshapeMapping::read(&p)?,
                None => BlendshapeMapping::arkit(),
            };
            let layout = layout.as_deref().map(MeshLayout::read).transpose()?;
            let options = ImportOptions {
                name,
                scale,
                layout,
                mtl,
                ..ImportOptions::default()
            };
            let (model, report) = import_files(&neutral, &shapes, &mapping, &options)?;
            write_atomically(&out, |p| write_glb(&model, p))?;
            eprint!("{report}");
            eprintln!("wrote {}", out.display());
            Ok(())
        }
        ModelCmd::Pose { model, set, out } => {
            refuse_overwrite(
                &out,
                &model.iter().map(PathBuf::as_path).collect::<Vec<_>>(),
            )?;
            let model = load_model(model.as_ref())?;
            let params = model.params_from_settings(&set)?;
            let mut pose = model.rest_pose();
            model.deform(&params, &mut pose);
            let obj = pose_to_obj(&model, &pose);
            write_atomically(&out, |p| {
                std::fs::write(p, obj).map_err(|e| Error::io(p, e))
            })?;
            eprintln!("wrote {}", out.display());
            Ok(())
        }
    }
}

/// The text `model info` prints.
pub fn info_text(model: &Model) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(s, "model: {}", model.name);
    let _ = writeln!(s, "parameters ({}):", model.parameters.len());
    for p in &model.parameters {
        let limits = if p.soft {
            format!("soft, hard limits [{:+.2}, {:+.2}]", p.hard_min, p.hard_max)
        } else {
            "hard".to_string()
        };
        let _ = writeln!(
            s,
            "  {:<22} {:<10} neutral {:+.2}  valid [{:+.2}, {:+.2}]  {:<32} {}",
            p.name,
            p.group.name(),
            p.neutral,
            p.min,
            p.max,
            limits,
            p.description
        );
    }
    let _ = writeln!(s, "meshes ({}):", model.meshes.len());
    for m in &model.meshes {
        let _ = writeln!(
            s,
            "  {:<16} {:<7} {:>6} vertices {:>6} triangles",
            m.name,
            m.material.name(),
            m.positions.len(),
            m.triangles.len()
        );
    }
    let _ = writeln!(
        s,
        "total: {} vertices, {} triangles",
        model.vertex_count(),
        model.triangle_count()
    );
    let _ = writeln!(
        s,
        "deformers: {} displacement fields, {} joints; {} landmarks, {} regions, {} virtual markers",
        model.displacements.len(),
        model.joints.len(),
        model.landmarks.len(),
        model.regions.len(),
        model.markers.len()
    );
    let pose = model.rest_pose();
    match model.tongue_volume(&pose) {
        Some(v) => {
            let _ = writeln!(s, "tongue volume: {:.0} mm³ ({:.1} cm³)", v, v / 1000.0);
        }
        None => {
            let _ = writeln!(s, "tongue volume: (no tongue)");
        }
    }
    s
}
