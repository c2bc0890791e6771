//! The links' state in a flight's log: topic `/flight/links`, message encoding `json`, schema
//! `smqt.flight.Links` (JSON Schema below), written at [`LINKS_RATE_HZ`] and at every phase
//! change. One message holds the flight's phase, then per vehicle (in the scenario's order) the
//! ages of its last heartbeat and attitude (s; `null` before the first), what its heartbeat
//! says (armed, in the external mode, landing), its battery voltage, and its link's counters
//! ([`LinkCounters`]: accepted, dropped by cause, sent); then the mocap's sample age and its
//! link's and decoder's counters. The counters are totals since the link opened, so a plot of
//! `vehicles[i].counters.wrong_address` shows when traffic from another address arrived (a
//! spoofer, or a second sender on a `udpin://` port after its first peer was locked in), and
//! `no_peer` how many frames a `udpin://` link held back before its peer spoke.

use serde::Serialize;
use smqt_sim::record::JsonChannel;

use crate::link::LinkCounters;
use crate::mocap::MocapCounters;

/// How often the links' state is logged (Hz).
pub const LINKS_RATE_HZ: f64 = 10.0;

/// The channel.
pub const LINKS_CHANNEL: JsonChannel = JsonChannel {
    topic: "/flight/links",
    schema_name: "smqt.flight.Links",
    schema: LINKS_SCHEMA,
};

const LINKS_SCHEMA: &str = r##"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "smqt.flight.Links",
  "type": "object",
  "$defs": {
    "counters": {
      "type": "object",
      "properties": {
        "datagrams": {"type": "integer"}, "accepted": {"type": "integer"},
        "wrong_address": {"type": "integer"}, "malformed": {"type": "integer"},
        "crc_error": {"type": "integer"}, "foreign_system": {"type": "integer"},
        "unsigned": {"type": "integer"}, "bad_signature": {"type": "integer"},
        "replayed": {"type": "integer"}, "unknown_message": {"type": "integer"},
        "sent": {"type": "integer"}, "send_errors": {"type": "integer"},
        "no_peer": {"type": "integer"}
      }
    }
  },
  "properties": {
    "t": {"type": "number", "description": "flight clock (s)"},
    "phase": {"type": "string"},
    "vehicles": {
      "type": "array",
      "items": {
        "type": "object",
        "properties": {
          "system_id": {"type": "integer"},
          "heartbeat_age_s": {"type": ["number", "null"]},
          "attitude_age_s": {"type": ["number", "null"]},
          "armed": {"type": ["boolean", "null"]},
          "external_mode": {"type": ["boolean", "null"]},
          "landing": {"type": ["boolean", "null"]},
          "battery_v": {"type": ["number", "null"]},
          "counters": {"$ref": "#/$defs/counters"}
        }
      }
    },
    "mocap": {
      "type": "object",
      "properties": {
        "age_s": {"type": ["number", "null"]},
        "link": {"$ref": "#/$defs/counters"},
        "decoder": {"type": "object"}
      }
    }
  }
}"##;

/// One vehicle's entry.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct VehicleLink {
    /// Its MAVLink system id.
    pub system_id: u8,
    /// Seconds since its last heartbeat.
    pub heartbeat_age_s: Option<f64>,
    /// Seconds since its last attitude.
    pub attitude_age_s: Option<f64>,
    /// Armed, from its last heartbeat.
    pub armed: Option<bool>,
    /// In the autopilot's external-attitude mode (PX4 OFFBOARD, ArduPilot GUIDED_NOGPS).
    pub external_mode: Option<bool>,
    /// In its land mode.
    pub landing: Option<bool>,
    /// Battery voltage (V).
    pub battery_v: Option<f64>,
    /// Its link's counters.
    pub counters: LinkCounters,
}

/// The mocap's entry.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct MocapLink {
    /// Seconds since the last sample was received.
    pub age_s: Option<f64>,
    /// Its link's counters.
    pub link: LinkCounters,
    /// Its decoder's counters.
    pub decoder: MocapCounters,
}

/// One `/flight/links` message.
#[derive(Clone, Debug, Serialize)]
pub struct LinksMessage<'a> {
    /// Flight clock (s).
    pub t: f64,
    /// The phase's name.
    pub phase: &'a str,
    /// Per vehicle.
    pub vehicles: &'a [VehicleLink],
    /// The mocap.
    pub mocap: MocapLink,
}

impl LinksMessage<'_> {
    /// As JSON (non-finite ages, which JSON cannot hold, become `null`).
    pub fn to_json(&self) -> String {
        // serde_json writes a non-finite f64 as null; nothing here can fail to serialise
        serde_json::to_string(self).unwrap_or_else(|e| format!("{{\"error\":\"{e}\"}}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The message is valid JSON with the schema's keys; a non-finite age is `null`.
    #[test]
    fn message_round_trips_through_serde_json() {
        let v = [VehicleLink {
            system_id: 1,
            heartbeat_age_s: Some(0.25),
            attitude_age_s: Some(f64::NAN),
            armed: Some(true),
            external_mode: Some(false),
            landing: None,
            battery_v: Some(16.1),
            counters: LinkCounters {
                accepted: 7,
                wrong_address: 3,
                ..LinkCounters::default()
            },
        }];
        let m = LinksMessage {
            t: 1.5,
            phase: "stream",
            vehicles: &v,
            mocap: MocapLink {
                age_s: None,
                link: LinkCounters::default(),
                decoder: MocapCounters::default(),
            },
        };
        let back: serde_json::Value = serde_json::from_str(&m.to_json()).unwrap();
        assert_eq!(back["phase"], "stream");
        assert_eq!(back["vehicles"][0]["counters"]["wrong_address"], 3);
        assert_eq!(back["vehicles"][0]["heartbeat_age_s"], 0.25);
        assert!(back["vehicles"][0]["attitude_age_s"].is_null());
        assert!(back["mocap"]["age_s"].is_null());
        let schema: serde_json::Value = serde_json::from_str(LINKS_SCHEMA).unwrap();
        for key in back.as_object().unwrap().keys() {
            assert!(
                schema["properties"].get(key).is_some(),
                "{key} not in the schema"
            );
        }
        // every counter (no_peer included) is in the schema's counters
        for key in back["vehicles"][0]["counters"].as_object().unwrap().keys() {
            assert!(
                schema["$defs"]["counters"]["properties"].get(key).is_some(),
                "counter {key} not in the schema"
            );
        }
        for key in back["vehicles"][0].as_object().unwrap().keys() {
            assert!(
                schema["properties"]["vehicles"]["items"]["properties"]
                    .get(key)
                    .is_some(),
                "{key} not in the schema"
            );
        }
    }
}
