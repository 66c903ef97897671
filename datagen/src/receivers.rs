//! Where a scene's receivers are: a grid on a floor plane (floor36's 32 x 64 is one), or the
//! user's own list of points, each with its normal.
//!
//! Invariants: receiver `i` of a grid is the centre of cell `(i / cols, i % cols)`, rows along
//! x and columns along y, facing +z; with [`Grid::FLOOR36`] the positions are
//! [`crate::scene::receiver_position`]'s bit for bit (the same operations on the same
//! numbers), so floor36 terms, labels and records do not depend on which path built them. A
//! point receiver's normal is stored as given (finite, non-zero) and the cosine divides by its
//! length, so a scene file round-trips bit for bit and a normal need not be exactly unit.
//! Every layout holds `1..=`[`MAX_RECEIVERS`] receivers; code that serves any scene asks
//! [`Receivers::len`], never `RECEIVERS` (floor36's count).

use std::sync::Arc;

use glam::DVec3;

use crate::oracle::MAX_MAGNITUDE;
use crate::scene::{COLS, FLOOR_X, FLOOR_Y, ROWS};

/// Most receivers one scene may hold (4,194,304: a 2,048 x 2,048 grid). A render keeps a few
/// words per term, so receivers x emitters is bounded again where a render is planned.
pub const MAX_RECEIVERS: usize = 1 << 22;

/// A `rows x cols` grid of cell centres on the plane `z`, rows along x over `x`, columns along
/// y over `y`, every receiver facing +z.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Grid {
    pub rows: usize,
    pub cols: usize,
    pub x: (f64, f64),
    pub y: (f64, f64),
    pub z: f64,
}

impl Grid {
    /// floor36's receivers (PROTOCOL §1).
    pub const FLOOR36: Grid = Grid { rows: ROWS, cols: COLS, x: FLOOR_X, y: FLOOR_Y, z: 0.0 };

    /// Centre of cell `id = r * cols + c`.
    #[inline]
    pub fn position(&self, id: usize) -> DVec3 {
        let (r, c) = (id / self.cols, id % self.cols);
        let dx = (self.x.1 - self.x.0) / self.rows as f64;
        let dy = (self.y.1 - self.y.0) / self.cols as f64;
        DVec3::new(self.x.0 + (r as f64 + 0.5) * dx, self.y.0 + (c as f64 + 0.5) * dy, self.z)
    }

    /// Why this grid cannot be modelled, if it cannot.
    pub fn check(&self) -> Result<(), String> {
        let in_range = |v: f64| v.is_finite() && v.abs() <= MAX_MAGNITUDE;
        if self.rows == 0 || self.cols == 0 {
            return Err(format!("a {} x {} grid has no receivers", self.rows, self.cols));
        }
        match self.rows.checked_mul(self.cols) {
            Some(n) if n <= MAX_RECEIVERS => {}
            _ => return Err(format!("{} x {} receivers is more than {MAX_RECEIVERS}", self.rows, self.cols)),
        }
        for (name, (lo, hi)) in [("x", self.x), ("y", self.y)] {
            if !(in_range(lo) && in_range(hi) && lo < hi && in_range(hi - lo)) {
                return Err(format!("{name} = [{lo}, {hi}] is not a finite range with {name}[0] < {name}[1]"));
            }
        }
        if !in_range(self.z) {
            return Err(format!("z = {} is not a finite height", self.z));
        }
        Ok(())
    }
}

/// Receivers given one by one: `positions[i]` faces `normals[i]`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Points {
    pub positions: Vec<DVec3>,
    pub normals: Vec<DVec3>,
}

/// A scene's receivers (cheap to clone: a point list is shared).
#[derive(Clone, Debug, PartialEq)]
pub enum Receivers {
    Grid(Grid),
    Points(Arc<Points>),
}

impl serde::Serialize for Receivers {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Receivers::Grid(g) => s.serialize_newtype_variant("Receivers", 0, "Grid", g),
            Receivers::Points(p) => s.serialize_newtype_variant("Receivers", 1, "Points", p.as_ref()),
        }
    }
}

impl Receivers {
    /// floor36's grid.
    pub const FLOOR36: Receivers = Receivers::Grid(Grid::FLOOR36);

    /// Number of receivers.
    #[inline]
    pub fn len(&self) -> usize {
        match self {
            Receivers::Grid(g) => g.rows * g.cols,
            Receivers::Points(p) => p.positions.len(),
        }
    }

    /// Always false for a valid layout ([`Receivers::check`] refuses an empty one).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Position of receiver `i`.
    #[inline]
    pub fn position(&self, i: usize) -> DVec3 {
        match self {
            Receivers::Grid(g) => g.position(i),
            Receivers::Points(p) => p.positions[i],
        }
    }

    /// The grid, if the receivers form one (images are drawn only for grids).
    pub fn grid(&self) -> Option<&Grid> {
        match self {
            Receivers::Grid(g) => Some(g),
            Receivers::Points(_) => None,
        }
    }

    /// Whether these are floor36's receivers (the studies' viewports and anchors pan across
    /// that grid).
    pub fn is_floor36(&self) -> bool {
        self.grid() == Some(&Grid::FLOOR36)
    }

    /// Why this layout cannot be modelled, if it cannot.
    pub fn check(&self) -> Result<(), String> {
        match self {
            Receivers::Grid(g) => g.check(),
            Receivers::Points(p) => {
                let n = p.positions.len();
                if n == 0 || n > MAX_RECEIVERS {
                    return Err(format!("{n} receivers, expected 1..={MAX_RECEIVERS}"));
                }
                if p.normals.len() != n {
                    return Err(format!("{} normals for {n} receivers", p.normals.len()));
                }
                let in_range = |v: DVec3| v.is_finite() && v.abs().max_element() <= MAX_MAGNITUDE;
                if let Some(i) = p.positions.iter().position(|&v| !in_range(v)) {
                    return Err(format!("receiver {i} is at {:?}, not a finite point", p.positions[i]));
                }
                // A normal's length must be a normal f64 after squaring, so the cosine's
                // division is well scaled.
                let usable = |v: DVec3| in_range(v) && (1e-100..=1e100).contains(&v.length());
                if let Some(i) = p.normals.iter().position(|&v| !usable(v)) {
                    return Err(format!("the normal of receiver {i}, {:?}, is zero or not finite", p.normals[i]));
                }
                Ok(())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// floor36's receiver formula as it was written before layouts existed: the grid path
    /// must give the same bits, or every shipped label and record would move.
    #[test]
    fn the_floor36_grid_is_the_original_formula_bit_for_bit() {
        let dx = (FLOOR_X.1 - FLOOR_X.0) / ROWS as f64;
        let dy = (FLOOR_Y.1 - FLOOR_Y.0) / COLS as f64;
        for id in 0..ROWS * COLS {
            let (r, c) = (id / COLS, id % COLS);
            let old = DVec3::new(FLOOR_X.0 + (r as f64 + 0.5) * dx, FLOOR_Y.0 + (c as f64 + 0.5) * dy, 0.0);
            let new = Receivers::FLOOR36.position(id);
            assert_eq!(new.to_array().map(f64::to_bits), old.to_array().map(f64::to_bits), "receiver {id}");
        }
        assert_eq!(Receivers::FLOOR36.len(), ROWS * COLS);
        assert!(Receivers::FLOOR36.is_floor36() && Receivers::FLOOR36.check().is_ok());
    }

    #[test]
    fn layouts_that_cannot_be_modelled_say_why() {
        let g = |rows, cols, x: (f64, f64)| Receivers::Grid(Grid { rows, cols, x, y: (0.0, 1.0), z: 0.0 }).check();
        assert!(g(1, 1, (0.0, 1.0)).is_ok());
        assert!(g(0, 5, (0.0, 1.0)).unwrap_err().contains("no receivers"));
        assert!(g(usize::MAX, 2, (0.0, 1.0)).unwrap_err().contains("more than"));
        assert!(g(2, 2, (1.0, 1.0)).unwrap_err().contains("x[0] < x[1]"));
        assert!(g(2, 2, (-f64::MAX, f64::MAX)).unwrap_err().contains("finite range"));
        let pts = |positions: Vec<DVec3>, normals: Vec<DVec3>| {
            Receivers::Points(Arc::new(Points { positions, normals })).check()
        };
        assert!(pts(vec![], vec![]).unwrap_err().contains("0 receivers"));
        assert!(pts(vec![DVec3::ZERO], vec![]).unwrap_err().contains("0 normals for 1"));
        assert!(pts(vec![DVec3::NAN], vec![DVec3::Z]).unwrap_err().contains("not a finite point"));
        assert!(pts(vec![DVec3::ZERO], vec![DVec3::splat(1e-200)]).unwrap_err().contains("zero or not finite"));
        assert!(pts(vec![DVec3::ZERO], vec![DVec3::new(0.0, 3.0, 4.0)]).is_ok());
    }
}
