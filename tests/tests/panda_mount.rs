//! The Panda's shipped camera mount (`robots/panda/servod.toml`, what
//! `servoctl demo --robot panda` gives both processes) is read alike by
//! servod and viper-sim, and is the MuJoCo plant's.

use std::path::Path;

const PANDA_MOUNT: &str = "../robots/panda/servod.toml";
const PANDA_TIP: &str = "panda_link8";

#[test]
fn the_shipped_panda_mount_is_the_mujoco_plants_and_both_processes_read_it() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mount = root.join(PANDA_MOUNT);
    let servod = daemon::config::load(&mount).expect("servod reads it");
    let plant = sim_plant::PlantConfig::load(&mount).expect("viper-sim reads it");
    let e_t = servod.camera.e_t_c_m.expect("a camera translation");
    let e_tu = servod.camera.e_thetau_c_rad.expect("a camera rotation");
    assert_eq!(plant.camera.e_t_c_m, e_t, "viper-sim mounts the same eMc");
    assert_eq!(plant.camera.e_thetau_c_rad, e_tu, "and the same rotation");
    assert_eq!(plant.tip_link.as_deref(), Some(PANDA_TIP), "on the flange");
    let mujoco = root.join("../plants/mujoco/servod-panda.toml");
    let m = daemon::config::load(&mujoco).expect("the MuJoCo plant's servod config");
    assert_eq!(
        (m.camera.e_t_c_m, m.camera.e_thetau_c_rad),
        (Some(e_t), Some(e_tu)),
        "the MuJoCo plant's camera mount is the same"
    );
}
