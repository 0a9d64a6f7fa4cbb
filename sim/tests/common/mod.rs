#![allow(dead_code)]
use dom_proto::scenario::ArmName;
use dom_proto::Scenario;
use dom_sim::{ArmCommand, Plant, Truth};

pub fn scenario(body: &str) -> Scenario {
    let text = format!("name = \"test\"\n[workspace]\nwidth = 640\nheight = 480\n{body}");
    Scenario::from_toml_str(&text).unwrap_or_else(|e| panic!("{e}\n{text}"))
}

/// Streams velocity commands (base frame, m/s) at the control rate.
pub struct Driver {
    pub seq: [u64; 2],
    pub rate_hz: f64,
}

impl Default for Driver {
    fn default() -> Self {
        Driver {
            seq: [0, 0],
            rate_hz: 100.0,
        }
    }
}

impl Driver {
    pub fn send(&mut self, p: &mut Plant, arm: ArmName, v: [f64; 2]) {
        let k = arm as usize;
        self.seq[k] += 1;
        let c = ArmCommand {
            seq: self.seq[k],
            stamp_ns: p.time_ns(),
            velocity_m_s: v,
        };
        // Rejections are counted by the plant; tests look at the arm state.
        let _ = p.command(arm, c);
    }

    /// Runs `seconds` with the velocity given by `f(plant)` for each arm; calls `each` with
    /// the truth after every control period.
    pub fn run(
        &mut self,
        p: &mut Plant,
        seconds: f64,
        mut f: impl FnMut(&Plant) -> Vec<(ArmName, [f64; 2])>,
        mut each: impl FnMut(&Plant, &Truth),
    ) {
        let n = (seconds * self.rate_hz).round() as usize;
        for _ in 0..n {
            for (arm, v) in f(p) {
                self.send(p, arm, v);
            }
            p.step(1.0 / self.rate_hz).unwrap();
            let t = p.truth();
            each(p, &t);
        }
    }
}
