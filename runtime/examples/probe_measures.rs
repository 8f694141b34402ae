//! Prints the articulatory measures of the default head for parameter settings given as
//! arguments (`NAME=VALUE …`, one pose per argument group separated by `/`).
use talkinghead::measures::{MeasureSet, MEASURE_NAMES};
use talkinghead::Model;

fn main() {
    let model = Model::default_head();
    let set = MeasureSet::new(&model);
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut pose = model.rest_pose();
    for group in args.split(|a| a == "/") {
        let params = match model.params_from_settings(group) {
            Ok(p) => p,
            Err(e) => {
                eprintln!("{e}");
                std::process::exit(1);
            }
        };
        model.deform(&params, &mut pose);
        let m = set.measure(&pose);
        let text: Vec<String> = MEASURE_NAMES
            .iter()
            .zip(m.values())
            .map(|(n, v)| format!("{}={v:.2}", n.trim_end_matches("_mm")))
            .collect();
        println!("{:<60} {}", group.join(" "), text.join(" "));
    }
}
