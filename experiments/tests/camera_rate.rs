//! The camera-rate experiment of issue 23 (`camera-rate --quick`): the
//! Viper, classic, on exact features and on a 30 Hz camera 40 ms late.
//! With prediction the 30 Hz loop converges below 0.5 px, close to the
//! exact case, and its command is smoother than hold-last's staircase;
//! at λ = 20 holding the frame overshoots and prediction does not.

use experiments::scenarios::camera_rate::{
    self, Arm, Mode, RunResult, CAM_30, CONVERGED_PX, EXACT,
};

fn describe(r: &RunResult) -> String {
    format!(
        "{} λ = {}: converged {}, t {:.2} s, overshoot {:.2} px, final {:.3} px, step {:.2e} rad/s at {:.3} s, start {:.1} px",
        r.case.label(),
        r.case.lambda,
        r.converged,
        r.t_conv_s,
        r.overshoot_px,
        r.final_px,
        r.max_step,
        r.max_step_t_s,
        r.initial_px
    )
}

#[test]
fn at_30_hz_and_40_ms_prediction_converges_near_the_exact_case_with_smaller_velocity_steps() {
    let runs = camera_rate::camera_rate(true, 2, false).expect("runs");
    for r in runs.runs.iter().chain(&runs.sweep) {
        println!("{}", describe(r));
    }
    let get = |camera, mode| {
        runs.get(Arm::Viper, "classic", camera, mode)
            .expect("the quick form runs this case")
    };
    let exact = get(EXACT, Mode::Prediction);
    let pred = get(CAM_30, Mode::Prediction);
    let hold = get(CAM_30, Mode::HoldLast);
    assert!(
        exact.converged,
        "exact features converge: {}",
        describe(exact)
    );
    assert!(
        pred.converged && pred.final_px < CONVERGED_PX,
        "30 Hz / 40 ms with prediction converges: {}",
        describe(pred)
    );
    assert!(
        pred.t_conv_s < 1.5 * exact.t_conv_s,
        "prediction converges within 50 % of the exact case's time: {:.2} vs {:.2} s",
        pred.t_conv_s,
        exact.t_conv_s
    );
    assert!(
        pred.max_step < hold.max_step,
        "prediction's largest velocity step {:.2e} < hold-last's {:.2e} rad/s",
        pred.max_step,
        hold.max_step
    );
    assert!(
        exact.max_step < hold.max_step,
        "exact features give no staircase: {:.2e} < hold-last's {:.2e}",
        exact.max_step,
        hold.max_step
    );
    let between = pred.max_step_between.max(hold.max_step_between);
    assert!(
        between < 0.1 * hold.max_step,
        "between frames the command changes little ({between:.2e}); the staircase is at the frames ({:.2e})",
        hold.max_step
    );
    let top = |mode| {
        runs.sweep_run(Arm::Viper, CAM_30, mode, 20.0)
            .expect("the quick sweep runs λ = 20")
    };
    let (hold20, pred20) = (top(Mode::HoldLast), top(Mode::Prediction));
    assert!(
        pred20.converged && hold20.converged,
        "both converge at λ = 20: {} / {}",
        describe(pred20),
        describe(hold20)
    );
    assert!(
        hold20.overshoot_px > 1.0 && pred20.overshoot_px < 0.1,
        "at λ = 20 holding the frame overshoots ({:.2} px), prediction does not ({:.3} px)",
        hold20.overshoot_px,
        pred20.overshoot_px
    );
    let stable_pred = runs.largest_stable_lambda(Arm::Viper, CAM_30, Mode::Prediction);
    let stable_hold = runs.largest_stable_lambda(Arm::Viper, CAM_30, Mode::HoldLast);
    assert!(
        stable_pred >= stable_hold,
        "prediction stays stable up to a λ ({stable_pred}) no smaller than hold-last's ({stable_hold})"
    );
}
