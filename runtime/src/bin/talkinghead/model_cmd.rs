//! `talkinghead model …`: info, export, import, pose.

use std::path::PathBuf;

use clap::Subcommand;
use talkinghead::model::obj::pose_to_obj;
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

/// Loads `path`, or builds the default head.
pub fn load_model(path: Option<&PathBuf>) -> Result<Model> {
    match path {
        None => Ok(Model::default_head()),
        Some(p) => Err(Error::Invalid(format!(
            "{}: model files are not supported yet",
            p.display()
        ))),
    }
}

/// Runs a `model` subcommand.
pub fn run(cmd: ModelCmd) -> Result<()> {
    match cmd {
        ModelCmd::Info { model } => {
            let model = load_model(model.as_ref())?;
            print!("{}", info_text(&model));
            Ok(())
        }
        ModelCmd::Pose { model, set, out } => {
            let model = load_model(model.as_ref())?;
            let params = model.params_from_settings(&set)?;
            let mut pose = model.rest_pose();
            model.deform(&params, &mut pose);
            std::fs::write(&out, pose_to_obj(&model, &pose)).map_err(|e| Error::io(&out, e))?;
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
            "  {:<22} neutral {:+.2}  valid [{:+.2}, {:+.2}]  {:<32} {}",
            p.name, p.neutral, p.min, p.max, limits, p.description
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
