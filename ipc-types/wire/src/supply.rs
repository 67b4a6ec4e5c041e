//! The supply on the bridge's wire: when an `execute`'s part is in its kit (`BridgeRequest.part_arrival_s`), the
//! `busy` answer of a skill the bridge holds until its part is there (`BridgeReply.waiting_for_part`), and when the
//! part's presence input rose, measured (`BridgeReply.part_arrived_s`).

use super::bridge::{BridgeInfo, BridgeReply, BridgeRequest};
use super::{TransportStatus, WireError};
use ipc_types::ids::PartId;

impl BridgeRequest {
    /// The same request with the skill's part in its kit `seconds` after the assembly's first skill.
    #[must_use]
    pub fn with_part_arrival(self, seconds: f64) -> BridgeRequest {
        BridgeRequest { part_arrival_s: seconds, ..self }
    }

    /// When the request says the skill's part is in its kit (None: as the bridge's cell says); validated by
    /// [`BridgeRequest::decode`] for `execute`.
    pub fn part_arrival(&self) -> Result<Option<f64>, WireError> {
        let seconds = self.part_arrival_s;
        if seconds.is_nan() {
            return Ok(None);
        }
        if !seconds.is_finite() {
            return Err(WireError::NotFinite { field: "part_arrival_s", value: seconds });
        }
        if seconds < 0.0 {
            return Err(WireError::Negative { field: "part_arrival_s", value: seconds });
        }
        Ok(Some(seconds))
    }
}

impl BridgeReply {
    /// The same result with when its part's presence input rose (None: the part signals nothing).
    #[must_use]
    pub fn with_part_arrived(self, seconds: Option<f64>) -> BridgeReply {
        BridgeReply { part_arrived_s: seconds.unwrap_or(f64::NAN), ..self }
    }

    /// `busy` for an `execute` whose part is not in its kit yet: nothing ran, `detail` says how long it still is.
    pub fn waiting_for_part(
        request: &BridgeRequest,
        part: PartId,
        assembly_elapsed_s: f64,
        bridge: &BridgeInfo,
        detail: &str,
    ) -> BridgeReply {
        BridgeReply {
            waiting_for_part: part.0,
            assembly_elapsed_s,
            ..BridgeReply::without_result(request, TransportStatus::Busy, bridge, detail)
        }
    }
}
