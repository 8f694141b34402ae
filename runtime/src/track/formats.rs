//! A track's other text formats: CSV (a `time` column, then one per name) and JSON
//! (`rate_hz`, `names`, and per frame its `time` and `values`, NaN as `null`), beside the TSV
//! files ([`super::tsv`]) the head reads back.

use super::Track;
use crate::error::{Error, Result};

impl Track {
    /// The track as CSV: a header `time,NAME,...`, then one row a frame (times to the
    /// microsecond, values as Rust prints them).
    pub fn to_csv(&self) -> String {
        let mut s = format!("time,{}\n", self.names().join(","));
        for i in 0..self.len() {
            s.push_str(&format!("{:.6}", self.time(i)));
            for v in self.frame(i) {
                s.push_str(&format!(",{v}"));
            }
            s.push('\n');
        }
        s
    }

    /// The track as pretty-printed JSON: `{"rate_hz", "names", "frames": [{"time",
    /// "values"}]}`; a NaN value is `null`.
    pub fn to_json(&self) -> String {
        let frames: Vec<serde_json::Value> = (0..self.len())
            .map(|i| {
                let vals: Vec<serde_json::Value> = self
                    .frame(i)
                    .iter()
                    .map(|v| {
                        serde_json::Number::from_f64(f64::from(*v))
                            .map_or(serde_json::Value::Null, serde_json::Value::Number)
                    })
                    .collect();
                serde_json::json!({"time": self.time(i), "values": vals})
            })
            .collect();
        let v =
            serde_json::json!({"rate_hz": self.rate(), "names": self.names(), "frames": frames});
        serde_json::to_string_pretty(&v).unwrap_or_default()
    }

    /// Writes the track as `format` (`tsv`, `csv` or `json`, any case), or as the file's
    /// extension says when `format` is `None`; under a temporary name, renamed into place
    /// when complete.
    pub fn write_as(&self, path: &std::path::Path, format: Option<&str>) -> Result<()> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        let fmt = format
            .map(str::to_ascii_lowercase)
            .or(ext)
            .unwrap_or_default();
        let text = match fmt.as_str() {
            "tsv" => self.to_tsv(),
            "csv" => self.to_csv(),
            "json" => self.to_json(),
            other => {
                return Err(Error::Invalid(format!(
                    "{}: unknown output format `{other}` (use .tsv, .csv or .json, or --format)",
                    path.display()
                )))
            }
        };
        crate::pipeline::output::write_atomically(path, |p| {
            std::fs::write(p, text).map_err(|e| Error::io(p, e))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_and_json_hold_every_frame_and_nan_is_null() {
        let mut t = Track::new(vec!["a".into(), "b".into()], 10.0, 0.5).unwrap();
        t.push_frame(&[1.0, f32::NAN]).unwrap();
        t.push_frame(&[2.5, -1.0]).unwrap();
        assert_eq!(t.to_csv(), "time,a,b\n0.500000,1,NaN\n0.600000,2.5,-1\n");
        let v: serde_json::Value = serde_json::from_str(&t.to_json()).unwrap();
        assert_eq!(v["rate_hz"], 10.0);
        assert_eq!(v["names"], serde_json::json!(["a", "b"]));
        assert_eq!(v["frames"][0]["values"], serde_json::json!([1.0, null]));
        assert_eq!(v["frames"][1]["time"], 0.6);
        let dir = std::env::temp_dir().join(format!("th-track-formats-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let e = t
            .write_as(&dir.join("x.txt"), None)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("x.txt") && e.contains("unknown output format `txt`"),
            "{e}"
        );
        t.write_as(&dir.join("x.txt"), Some("CSV")).unwrap();
        assert_eq!(
            std::fs::read_to_string(dir.join("x.txt")).unwrap(),
            t.to_csv()
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
