//! The frame of one tick: world axes rotated by the USV's heading, origin
//! at the object. The QP lives in it; the output goes back to world ENU.

use hal::EnuPoint;

#[derive(Debug, Clone, Copy)]
pub(crate) struct Frame {
    pub origin: EnuPoint,
    pub yaw: f64,
    pub c: f64,
    pub s: f64,
}

impl Frame {
    pub fn new(origin: EnuPoint, yaw: f64) -> Self {
        let (s, c) = yaw.sin_cos();
        Frame { origin, yaw, c, s }
    }
    pub fn vec_in(&self, x: f64, y: f64) -> [f64; 2] {
        [self.c * x + self.s * y, -self.s * x + self.c * y]
    }
    pub fn point_in(&self, p: EnuPoint) -> [f64; 2] {
        self.vec_in(p.x - self.origin.x, p.y - self.origin.y)
    }
    pub fn vec_out(&self, v: [f64; 2]) -> [f64; 2] {
        [self.c * v[0] - self.s * v[1], self.s * v[0] + self.c * v[1]]
    }
    pub fn point_out(&self, v: [f64; 2], z: f64) -> EnuPoint {
        let w = self.vec_out(v);
        EnuPoint::new(self.origin.x + w[0], self.origin.y + w[1], z)
    }
}
