//! The scheme names clients check before starting anything
//! (`shm_types::SCHEME_NAMES`) are the names servod's registry serves.

use daemon::controller::DIMS;
use servo::registry::Registry;

#[test]
fn the_wire_list_of_scheme_names_is_the_registrys() {
    let registry = Registry::new(DIMS);
    let names: Vec<&str> = registry.names().collect();
    assert_eq!(
        names,
        shm_types::SCHEME_NAMES,
        "update shm_types::SCHEME_NAMES"
    );
}
