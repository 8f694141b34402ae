//! The skin: one closed grid of rows (contours around the head) and columns (angles), with the
//! mouth slit cut along the row at y = 0 so that the lips can part. Millimetres, head frame.

use glam::Vec3;

use super::face::{self, Row, MOUTH_HALF_WIDTH};
use super::util::{fan, lerp, quad, smoothstep};
use crate::model::{Material, Mesh};

/// The skin mesh and what the rest of the head attaches to it.
pub struct Skin {
    /// The mesh.
    pub mesh: Mesh,
    /// Upper edge of the mouth slit (upper lip inner contour), from the right corner to the
    /// left corner inclusive.
    pub slit_upper: Vec<u32>,
    /// Lower edge of the mouth slit, same order; its first and last entries are the corners
    /// (shared with `slit_upper`).
    pub slit_lower: Vec<u32>,
    /// Whether a vertex belongs to the lower face (below the slit, moves with the jaw).
    pub lower: Vec<bool>,
}

/// Column angles: dense at the face, sparse at the back of the head.
fn column_angles(n: usize) -> Vec<f32> {
    // Integrate the density 1 + 2.6 exp(−(θ/0.8)²) over (−π, π] and invert numerically.
    let density = |t: f32| 1.0 + 2.6 * (-(t / 0.8).powi(2)).exp();
    let steps = 4000;
    let mut cum = Vec::with_capacity(steps + 1);
    let mut acc = 0.0f32;
    cum.push(0.0);
    let dt = 2.0 * std::f32::consts::PI / steps as f32;
    for i in 0..steps {
        let t = -std::f32::consts::PI + (i as f32 + 0.5) * dt;
        acc += density(t) * dt;
        cum.push(acc);
    }
    let total = acc;
    let mut out = Vec::with_capacity(n);
    let mut k = 0;
    for j in 0..n {
        // j = n/2 is the front midline.
        let target = total * j as f32 / n as f32;
        while k < steps && cum[k + 1] < target {
            k += 1;
        }
        let f = (target - cum[k]) / (cum[k + 1] - cum[k]).max(1e-9);
        out.push(-std::f32::consts::PI + (k as f32 + f) * dt);
    }
    out
}

/// Row heights (at the front) from the crown to the chin, dense where details are.
fn row_heights() -> Vec<f32> {
    let mut ys = Vec::new();
    let mut y = 178.5f32;
    while y > -36.0 {
        ys.push(y);
        let step = if y > 150.0 {
            7.0
        } else if y > 90.0 {
            6.0
        } else if y > 80.0 {
            3.0
        } else if y > 60.0 {
            1.6
        } else if y > 30.0 {
            3.0
        } else if y > 15.0 {
            1.8
        } else if y > 8.0 {
            1.4
        } else if y > -12.0 {
            1.1
        } else {
            3.0
        };
        y -= step;
    }
    ys.push(-36.0);
    // Make sure a row lies exactly on the mouth line.
    if let Some(i) = ys.iter().position(|&v| v.abs() < 0.5) {
        ys[i] = 0.0;
    }
    ys
}

/// The neck's row with front height `y_front` and back height `y_back`: slightly wider and more
/// forward towards the shoulders.
fn neck(y_front: f32, y_back: f32) -> Row {
    let down = smoothstep(-68.0, -150.0, y_front);
    Row {
        y_front,
        y_side: lerp(y_front, y_back, 0.5),
        y_back,
        z_front: lerp(-17.0, -9.0, down),
        z_back: lerp(-124.0, -118.0, down),
        width: lerp(50.0, 55.0, down),
        widest: 0.5,
        n_front: 2.0,
        features: false,
    }
}

/// Every row from the crown down: the head rows at `ys` (with features), then under the chin,
/// then the neck.
fn all_rows(ys: &[f32]) -> Vec<Row> {
    let mut rows: Vec<Row> = ys.iter().map(|&y| face::head_row(y)).collect();
    let chin = face::head_row(-36.0);
    let neck_top = neck(-70.0, -50.0);
    // Under the chin: the front follows a curve from the chin down and back to the throat
    // (a quadratic Bézier in the midsagittal plane), the sides and the back blend linearly.
    let under = 8;
    let (a_y, a_z) = (chin.y_front, chin.z_front);
    let (c_y, c_z) = (-49.0, a_z - 3.0);
    let (b_y, b_z) = (neck_top.y_front, neck_top.z_front);
    for k in 1..=under {
        let t = k as f32 / (under + 1) as f32;
        let bez = |p0: f32, p1: f32, p2: f32| {
            (1.0 - t) * (1.0 - t) * p0 + 2.0 * t * (1.0 - t) * p1 + t * t * p2
        };
        rows.push(Row {
            y_front: bez(a_y, c_y, b_y),
            y_side: lerp(chin.y_side, neck_top.y_side, t),
            y_back: lerp(chin.y_back, neck_top.y_back, t),
            z_front: bez(a_z, c_z, b_z),
            z_back: lerp(chin.z_back, neck_top.z_back, t),
            width: lerp(chin.width, neck_top.width, smoothstep(0.2, 1.0, t)),
            widest: lerp(chin.widest, neck_top.widest, t),
            n_front: lerp(chin.n_front, 2.0, t),
            features: true,
        });
    }
    for k in 0..7 {
        let t = k as f32 / 6.0;
        rows.push(neck(lerp(-70.0, -150.0, t), lerp(-50.0, -150.0, t)));
    }
    rows
}

/// The skin's vertices while they are laid out: position, colour and whether each is on the
/// lower face, plus the index of each row's first vertex.
struct Grid {
    positions: Vec<Vec3>,
    colors: Vec<[f32; 3]>,
    lower: Vec<bool>,
    row_start: Vec<u32>,
}

impl Grid {
    /// The top cap vertex, then one vertex per row and column (rows below `mouth_row` are the
    /// lower face).
    fn new(rows: &[Row], thetas: &[f32], mouth_row: usize) -> Grid {
        let mut g = Grid {
            positions: Vec::new(),
            colors: Vec::new(),
            lower: Vec::new(),
            row_start: Vec::new(),
        };
        let top = {
            let r = face::head_row(179.5);
            let p = r.point(0.0);
            Vec3::new(0.0, p[1] + 1.5, lerp(r.z_front, r.z_back, 0.5))
        };
        g.push(top, face::skin_colour(0.0, top.y, top.z, 1.0), false);
        for (ri, row) in rows.iter().enumerate() {
            g.row_start.push(g.positions.len() as u32);
            for &th in thetas {
                let [x, y, z0] = row.point(th);
                let front_w = smoothstep(-0.25, 0.45, th.cos());
                let z = if row.features {
                    z0 + face::feature_offset(x, y, z0) * front_w
                } else {
                    z0
                };
                let hair = face::hair_amount(x, y, z);
                g.push(
                    Vec3::new(x, y, z),
                    face::skin_colour(x, y, z, hair),
                    ri > mouth_row,
                );
            }
        }
        g
    }

    fn push(&mut self, p: Vec3, colour: [f32; 3], lower: bool) {
        self.positions.push(p);
        self.colors.push(colour);
        self.lower.push(lower);
    }

    /// Duplicates the slit vertices of the mouth row: the originals become the upper lip edge,
    /// the copies the lower lip edge. Returns (upper edge, lower edge, the copy of each column
    /// or `u32::MAX`); both edges run from the right corner to the left one.
    fn cut_slit(&mut self, thetas: &[f32], mouth_row: usize) -> (Vec<u32>, Vec<u32>, Vec<u32>) {
        let cols = thetas.len();
        let mr = self.row_start[mouth_row];
        let slit_cols: Vec<usize> = (0..cols)
            .filter(|&j| {
                self.positions[mr as usize + j].x.abs() < MOUTH_HALF_WIDTH - 0.01
                    && thetas[j].cos() > 0.0
            })
            .collect();
        let first = *slit_cols.first().expect("slit columns");
        let last = *slit_cols.last().expect("slit columns");
        let corner_r = mr + first as u32 - 1;
        let corner_l = mr + last as u32 + 1;
        let mut copy_of = vec![u32::MAX; cols];
        for &j in &slit_cols {
            let src = (mr as usize) + j;
            copy_of[j] = self.positions.len() as u32;
            self.push(self.positions[src], self.colors[src], true);
        }
        let mut slit_upper = vec![corner_r];
        let mut slit_lower = vec![corner_r];
        for &j in &slit_cols {
            slit_upper.push(mr + j as u32);
            slit_lower.push(copy_of[j]);
        }
        slit_upper.push(corner_l);
        slit_lower.push(corner_l);
        (slit_upper, slit_lower, copy_of)
    }

    /// The triangles of the top cap and the bands between the rows (under the slit the bands
    /// use the lower copies), then a cap closing the neck. The contour runs with increasing
    /// angle (from the back through the subject's right, the front, to the left); rows go
    /// downwards. Outward winding: (r,c) (r+1,c) (r+1,c+1).
    fn triangles(&mut self, cols: usize, mouth_row: usize, copy_of: &[u32]) -> Vec<[u32; 3]> {
        let row_start = &self.row_start;
        let n_rows = row_start.len();
        let mut tris = Vec::new();
        let first_ring: Vec<u32> = (0..cols as u32).map(|j| row_start[0] + j).collect();
        fan(&mut tris, 0, &first_ring, false);
        for r in 0..n_rows - 1 {
            for j in 0..cols {
                let j1 = (j + 1) % cols;
                let mut a = row_start[r] + j as u32;
                let mut b = row_start[r] + j1 as u32;
                let d = row_start[r + 1] + j as u32;
                let e = row_start[r + 1] + j1 as u32;
                if r == mouth_row {
                    if copy_of[j] != u32::MAX {
                        a = copy_of[j];
                    }
                    if copy_of[j1] != u32::MAX {
                        b = copy_of[j1];
                    }
                }
                quad(&mut tris, a, d, e, b, false);
            }
        }
        let bottom_ring: Vec<u32> = (0..cols as u32)
            .map(|j| row_start[n_rows - 1] + j)
            .collect();
        let c = bottom_ring
            .iter()
            .map(|&i| self.positions[i as usize])
            .sum::<Vec3>()
            / cols as f32;
        let apex = self.positions.len() as u32;
        self.push(c, face::skin_colour(0.0, c.y, c.z, 0.0), true);
        fan(&mut tris, apex, &bottom_ring, true);
        tris
    }
}

/// Builds the skin.
pub fn build() -> Skin {
    let cols = 68usize;
    let thetas = column_angles(cols);
    let ys = row_heights();
    let rows = all_rows(&ys);
    let mouth_row = ys.iter().position(|&y| y == 0.0).expect("a row at y = 0");
    let mut grid = Grid::new(&rows, &thetas, mouth_row);
    let (slit_upper, slit_lower, copy_of) = grid.cut_slit(&thetas, mouth_row);
    let tris = grid.triangles(cols, mouth_row, &copy_of);
    let mut mesh = Mesh::new("skin", Material::Skin, grid.positions, tris);
    mesh.colors = grid.colors;
    Skin {
        mesh,
        slit_upper,
        slit_lower,
        lower: grid.lower,
    }
}
