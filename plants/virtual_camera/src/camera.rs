//! The scene the virtual camera sees: the arm's model (URDF chain), the
//! camera mount eMc and intrinsics, and the target, from a viper-sim
//! configuration (`sim_plant::PlantConfig`: `q0`, `[camera]`, `[target]`),
//! observed exactly as viper-sim's camera observes it (`sim_plant::Scene`).

use kinematics::{Robot, MAX_DOF};
use shm_types::SensorSample;
use sim_plant::{PlantConfig, RobotModel, Scene};

/// The arm's model and the scene it sees.
pub struct Camera {
    cfg: PlantConfig,
    model: RobotModel,
    /// q at which the target pose cMo of the configuration holds (None:
    /// the first joint sample observed).
    q0: Option<[f64; MAX_DOF]>,
    scene: Option<Scene>,
}

impl Camera {
    /// From a viper-sim configuration's text; `robot` (spec, base, tip)
    /// overrides its `robot`, `base_link`, `tip_link`.
    pub fn from_toml(
        text: &str,
        robot: Option<(&str, Option<&str>, Option<&str>)>,
    ) -> anyhow::Result<Self> {
        let mut cfg: PlantConfig = toml::from_str(text)?;
        if let Some((spec, base, tip)) = robot {
            cfg.robot = spec.to_string();
            cfg.base_link = base.map(str::to_string);
            cfg.tip_link = tip.map(str::to_string);
        }
        cfg.validate()?;
        let setup = cfg.joints()?;
        let q0 = cfg.q0.is_some().then_some(setup.q0);
        Ok(Self {
            model: setup.model,
            cfg,
            q0,
            scene: None,
        })
    }

    pub fn robot(&self) -> &dyn Robot {
        self.model.robot()
    }

    /// The frame exposed at joint positions `q` (everything but seq, stamp
    /// and joint_seq); places the target on the first call.
    pub fn observe(&mut self, q: &[f64; MAX_DOF], out: &mut SensorSample) {
        if self.scene.is_none() {
            let q0 = self.q0.unwrap_or(*q);
            let f_m_e0 = self.robot().f_m_e(&q0);
            self.scene = Some(Scene::new(&self.cfg, &f_m_e0));
        }
        let f_m_e = self.robot().f_m_e(q);
        if let Some(scene) = &self.scene {
            scene.observe(&f_m_e, 0.0, out);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn shipped(rel: &str) -> String {
        let p = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../..")
            .join(rel);
        std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
    }

    #[test]
    fn the_shipped_camera_mount_is_servods() {
        let cam: toml::Value = toml::from_str(&shipped("plants/franka/camera-fr3.toml")).unwrap();
        let servod: toml::Value =
            toml::from_str(&shipped("plants/franka/servod-fr3.toml")).unwrap();
        for key in ["e_t_c_m", "e_thetau_c_rad"] {
            assert_eq!(
                cam["camera"][key], servod["camera"][key],
                "[camera].{key} of the camera and of servod"
            );
        }
    }

    /// The Panda of robots/ stands in for the FR3 (the project ships no FR3
    /// URDF): at q0 the camera sees the target at the configured cMo.
    #[test]
    fn at_q0_the_target_is_where_the_configuration_puts_it_and_moves_with_the_arm() {
        let urdf = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../robots/panda/panda.urdf");
        let spec = format!("urdf:{}", urdf.display());
        let text = shipped("plants/franka/camera-fr3.toml");
        let mut cam = Camera::from_toml(
            &text,
            Some((&spec, Some("panda_link0"), Some("panda_link8"))),
        )
        .expect("the shipped scene on the Panda");
        let q0 = [0.0, 0.0, 0.0, -1.57, 0.0, 1.57, 0.785];
        let mut s = SensorSample::default();
        cam.observe(&q0, &mut s);
        assert_eq!(s.n_points, 4);
        for (got, want) in s.c_t_o_m.iter().zip([0.03, 0.02, 0.6]) {
            assert!((got - want).abs() < 1e-9, "cMo translation {:?}", s.c_t_o_m);
        }
        assert!(
            s.points().iter().all(|p| p.visible == 1),
            "all four points in view"
        );
        let u0 = s.points[0].u_px;
        let mut q = q0;
        q[0] += 0.05;
        cam.observe(&q, &mut s);
        assert!(
            (s.points[0].u_px - u0).abs() > 1.0,
            "a joint motion moves the image"
        );
        assert!((s.c_t_o_m[2] - 0.6).abs() < 0.05, "the target stays ahead");
    }
}
