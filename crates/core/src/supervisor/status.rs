//! What a joint and the controller are in: [`Mode`], why a joint holds
//! ([`HoldReason`]) and why the controller faulted ([`Fault`]), each with its log code
//! and name.

#[cfg(doc)]
use super::SafetyLimits;

/// A joint's control mode. The discriminants are the log codes ([`Mode::code`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[repr(u8)]
pub enum Mode {
    /// D-PD position control (approach, or a joint that never touches).
    #[default]
    Position = 0,
    /// I-PD force control.
    Force = 1,
    /// Position control holding where the joint was when it left force control.
    Hold = 2,
    /// Torque off after a fault.
    Fault = 3,
}

impl Mode {
    /// Every mode, in code order.
    pub const ALL: [Mode; 4] = [Mode::Position, Mode::Force, Mode::Hold, Mode::Fault];

    /// A small integer for logs: 0 position, 1 force, 2 hold, 3 fault.
    pub fn code(self) -> u8 {
        self as u8
    }

    /// The mode of a log code, `None` for an unknown code.
    pub fn from_code(code: u8) -> Option<Mode> {
        Mode::ALL.into_iter().find(|m| m.code() == code)
    }

    /// The name used in logs and in Python: "position", "force", "hold", "fault".
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Position => "position",
            Mode::Force => "force",
            Mode::Hold => "hold",
            Mode::Fault => "fault",
        }
    }
}

impl core::fmt::Display for Mode {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Why a joint went to [`Mode::Hold`]. The discriminants are the log codes
/// ([`HoldReason::code`]; 0 in a log means not holding).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum HoldReason {
    /// Force mode travelled beyond [`SafetyLimits::force_travel`], or lost the push for
    /// [`SafetyLimits::contact_lost_time`]: the surface is gone.
    ContactLost = 1,
    /// Force mode estimate beyond [`SafetyLimits::contact_torque`]: backs off to `θ_0`.
    ContactTorque = 2,
    /// Position mode estimate beyond [`SafetyLimits::moving_torque`]: a collision; backs
    /// off to where the contact began.
    MovingTorque = 3,
    /// Load speed beyond [`SafetyLimits::link_speed`].
    Speed = 4,
    /// Load angle outside `[position_min, position_max]`.
    Position = 5,
    /// More than [`SafetyLimits::chatter_separations`] separations in force mode within
    /// about [`SafetyLimits::chatter_window`]: backs off to `θ_0`.
    Chatter = 6,
}

impl HoldReason {
    /// Every reason, in code order.
    pub const ALL: [HoldReason; 6] = [
        HoldReason::ContactLost,
        HoldReason::ContactTorque,
        HoldReason::MovingTorque,
        HoldReason::Speed,
        HoldReason::Position,
        HoldReason::Chatter,
    ];

    /// A small integer for logs: 1 contact lost, 2 contact torque, 3 moving torque,
    /// 4 speed, 5 position, 6 chatter (0 = not holding).
    pub fn code(self) -> u8 {
        self as u8
    }

    /// The reason of a log code, `None` for 0 (not holding) or an unknown code.
    pub fn from_code(code: u8) -> Option<HoldReason> {
        HoldReason::ALL.into_iter().find(|h| h.code() == code)
    }

    /// The name used in logs and in Python: "contact_lost", "contact_torque",
    /// "moving_torque", "speed", "position", "chatter".
    pub fn as_str(self) -> &'static str {
        match self {
            HoldReason::ContactLost => "contact_lost",
            HoldReason::ContactTorque => "contact_torque",
            HoldReason::MovingTorque => "moving_torque",
            HoldReason::Speed => "speed",
            HoldReason::Position => "position",
            HoldReason::Chatter => "chatter",
        }
    }
}

impl core::fmt::Display for HoldReason {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Why the controller faulted. `joint` is the joint index. [`Fault::code`] gives the
/// kind's log code (0 in a log means no fault).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fault {
    /// A measured angle or current was NaN or infinite.
    NonFiniteInput { joint: u8 },
    /// `|θ_M|` beyond [`SafetyLimits::motor_angle`].
    ImplausibleAngle { joint: u8 },
    /// `|I|` beyond `current_factor` times the current limit.
    ImplausibleCurrent { joint: u8 },
    /// The encoder moved faster than [`SafetyLimits::motor_speed`] allows in one sample.
    EncoderJump { joint: u8 },
    /// The position reference was NaN or infinite.
    NonFiniteReference { joint: u8 },
    /// A computed current was not finite (should never happen; guarded anyway).
    NonFiniteOutput { joint: u8 },
}

impl Fault {
    /// The kind as a small integer for logs: 1 non-finite input, 2 implausible angle,
    /// 3 implausible current, 4 encoder jump, 5 non-finite reference, 6 non-finite output
    /// (0 = no fault).
    pub fn code(self) -> u8 {
        match self {
            Fault::NonFiniteInput { .. } => 1,
            Fault::ImplausibleAngle { .. } => 2,
            Fault::ImplausibleCurrent { .. } => 3,
            Fault::EncoderJump { .. } => 4,
            Fault::NonFiniteReference { .. } => 5,
            Fault::NonFiniteOutput { .. } => 6,
        }
    }

    /// The joint the fault was found on.
    pub fn joint(self) -> u8 {
        match self {
            Fault::NonFiniteInput { joint }
            | Fault::ImplausibleAngle { joint }
            | Fault::ImplausibleCurrent { joint }
            | Fault::EncoderJump { joint }
            | Fault::NonFiniteReference { joint }
            | Fault::NonFiniteOutput { joint } => joint,
        }
    }

    /// The kind's name used in logs and in Python: "non_finite_input",
    /// "implausible_angle", "implausible_current", "encoder_jump", "non_finite_reference",
    /// "non_finite_output".
    pub fn as_str(self) -> &'static str {
        Self::name_of_code(self.code()).unwrap_or("")
    }

    /// The kind's name of a log code ([`Fault::code`]), `None` for 0 or an unknown code.
    pub fn name_of_code(code: u8) -> Option<&'static str> {
        Some(match code {
            1 => "non_finite_input",
            2 => "implausible_angle",
            3 => "implausible_current",
            4 => "encoder_jump",
            5 => "non_finite_reference",
            6 => "non_finite_output",
            _ => return None,
        })
    }
}

impl core::fmt::Display for Fault {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let joint = self.joint();
        let what = match self {
            Fault::NonFiniteInput { .. } => "non-finite measurement",
            Fault::ImplausibleAngle { .. } => "implausible motor angle",
            Fault::ImplausibleCurrent { .. } => "implausible current",
            Fault::EncoderJump { .. } => "encoder jump",
            Fault::NonFiniteReference { .. } => "non-finite reference",
            Fault::NonFiniteOutput { .. } => "non-finite output",
        };
        write!(f, "joint {joint}: {what}")
    }
}
