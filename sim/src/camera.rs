//! The top-down camera: what a tracker would report at the camera rate.
//!
//! A frame holds the tracked feedback points with Gaussian noise (`camera.noise_px` per
//! coordinate) and dropouts (`camera.dropout`: a dropped point is reported as `None`), the
//! object's silhouette contour (the outer boundary of the mesh, noise-free), the
//! end-effector pixel positions (from the arms' calibrated kinematics, exact), the frame's
//! sim-time stamp (ns) and its sequence number.

use crate::object::{MaterialPoint, Mesh};
use dom_proto::geom::Point;
use dom_proto::scenario::CameraSpec;
use dom_proto::Rng;

pub use dom_proto::msg::plant::{EePixel, Observation, TrackedPoint};

#[derive(Clone, Debug)]
pub(crate) struct Camera {
    spec: CameraSpec,
    rng: Rng,
    next_k: u64,
    pub last: Option<Observation>,
}

impl Camera {
    pub fn new(spec: CameraSpec, rng: Rng) -> Camera {
        Camera {
            spec,
            rng,
            next_k: 0,
            last: None,
        }
    }

    /// Sim time of the next frame, ns.
    pub fn next_frame_ns(&self) -> u64 {
        (self.next_k as f64 * 1e9 / self.spec.rate_hz).round() as u64
    }

    pub fn capture(
        &mut self,
        stamp_ns: u64,
        mesh: &Mesh,
        feedback: &[(String, MaterialPoint)],
        ee: Vec<EePixel>,
    ) {
        let mut pts = Vec::with_capacity(feedback.len());
        for (id, mp) in feedback {
            let p = mp.position(&mesh.x);
            let dropped = self.rng.chance(self.spec.dropout);
            let n = Point::new(self.rng.normal(), self.rng.normal()) * self.spec.noise_px;
            pts.push(TrackedPoint {
                id: id.clone(),
                px: (!dropped).then_some(p + n),
            });
        }
        self.last = Some(Observation {
            seq: self.next_k,
            stamp_ns,
            feedback: pts,
            contour: mesh.contour(),
            ee,
        });
        self.next_k += 1;
    }
}
