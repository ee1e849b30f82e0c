//! One UAV's action and the rules for accepting it.

use aeris_msgs::layout::ACTION_SIZE;

/// [dx, dy, dz, δ₁, δ₂, ρ], each in [−1, 1].
pub type Action = [f32; ACTION_SIZE];

/// Hover, beams straight at the users, even power split.
pub const FALLBACK_ACTION: Action = [0.0; ACTION_SIZE];

/// What the world did with a UAV's action for one slot. The codes are `WorldState.action_status`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActionStatus {
    Accepted,
    /// No action for this slot arrived before the deadline.
    Timeout,
    /// Wrong length or wrong uav_id.
    Malformed,
    /// A NaN or infinite value.
    NonFinite,
}

impl ActionStatus {
    pub fn code(self) -> u8 {
        use aeris_msgs::WorldState as W;
        match self {
            ActionStatus::Accepted => W::ACTION_ACCEPTED,
            ActionStatus::Timeout => W::FALLBACK_TIMEOUT,
            ActionStatus::Malformed => W::FALLBACK_MALFORMED,
            ActionStatus::NonFinite => W::FALLBACK_NON_FINITE,
        }
    }

    pub fn is_fallback(self) -> bool {
        self != ActionStatus::Accepted
    }
}

/// The action the world applies for `raw`, and why. Values outside [−1, 1] are clamped; a non-finite value
/// or a wrong length rejects the whole action in favour of the fallback.
pub fn resolve_action(raw: &[f32]) -> (Action, ActionStatus) {
    if raw.len() != ACTION_SIZE {
        return (FALLBACK_ACTION, ActionStatus::Malformed);
    }
    if raw.iter().any(|v| !v.is_finite()) {
        return (FALLBACK_ACTION, ActionStatus::NonFinite);
    }
    let mut action = FALLBACK_ACTION;
    for (out, v) in action.iter_mut().zip(raw) {
        *out = v.clamp(-1.0, 1.0);
    }
    (action, ActionStatus::Accepted)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clamps_and_rejects() {
        assert_eq!(
            resolve_action(&[2.0, -3.0, 0.5, 0.0, 1.0, -1.0]),
            ([1.0, -1.0, 0.5, 0.0, 1.0, -1.0], ActionStatus::Accepted)
        );
        assert_eq!(resolve_action(&[0.0; 5]), (FALLBACK_ACTION, ActionStatus::Malformed));
        assert_eq!(resolve_action(&[0.0, f32::NAN, 0.0, 0.0, 0.0, 0.0]).1, ActionStatus::NonFinite);
        assert_eq!(resolve_action(&[0.0, 0.0, 0.0, 0.0, 0.0, f32::INFINITY]).1, ActionStatus::NonFinite);
    }
}
