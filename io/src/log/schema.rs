//! The log's channels and their fields, written once: the writer's JSON, the JSON Schemas, the
//! reader's decoding, the CSV headers and the plot selectors all come from these tables.

use super::record::{ControllerState, Event, EventKind, EventText, Record};

/// A channel (MCAP topic) of the log.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum LogChannel {
    /// The six references after the supervisor.
    References,
    /// The six commands sent to the backend.
    Commands,
    /// Actuator load cells and strokes, yaw encoder, roller and wheelset speeds and displacements.
    Feedback,
    /// The six wheel-roller contact forces of a dynamometric wheelset.
    ContactForces,
    /// The controller's state.
    State,
    /// Wake latency and compute time of the tick.
    Timing,
    /// Mode changes, warnings, alarms, stops, E-stops and operator commands.
    Events,
}

/// The JSON type of a field.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FieldKind {
    /// A JSON number holding an f64 (written with the shortest representation that reads back
    /// bit for bit; non-finite values are written as `null` and read back as NaN).
    Float,
    /// A non-negative JSON integer (u64).
    Integer,
    /// A JSON string.
    Text,
}

/// Where a field's value lives in a [`Record`] or an [`Event`].
#[derive(Clone, Copy)]
pub(crate) enum Access {
    RecF64(fn(&Record) -> f64, fn(&mut Record, f64)),
    RecU64(fn(&Record) -> u64, fn(&mut Record, u64)),
    StateCode,
    StateName,
    EvF64(fn(&Event) -> f64, fn(&mut Event, f64)),
    EvU64(fn(&Event) -> u64, fn(&mut Event, u64)),
    EvKind,
    EvText,
}

/// One field of a channel's messages.
#[derive(Clone, Copy)]
pub struct Field {
    pub name: &'static str,
    /// SI unit, "" for counts and codes.
    pub unit: &'static str,
    pub kind: FieldKind,
    pub doc: &'static str,
    pub(crate) access: Access,
}

impl std::fmt::Debug for Field {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Field")
            .field("name", &self.name)
            .field("unit", &self.unit)
            .field("kind", &self.kind)
            .finish()
    }
}

impl Field {
    /// The column header: `name [unit]`, or `name` for a field without a unit.
    pub fn header(&self) -> String {
        if self.unit.is_empty() {
            self.name.to_string()
        } else {
            format!("{} [{}]", self.name, self.unit)
        }
    }
}

macro_rules! rec_f64 {
    ($name:literal, $unit:literal, $doc:literal, $($path:tt)+) => {
        Field {
            name: $name,
            unit: $unit,
            kind: FieldKind::Float,
            doc: $doc,
            access: Access::RecF64(|r| r.$($path)+, |r, v| r.$($path)+ = v),
        }
    };
}

macro_rules! rec_u64 {
    ($name:literal, $unit:literal, $doc:literal, $($path:tt)+) => {
        Field {
            name: $name,
            unit: $unit,
            kind: FieldKind::Integer,
            doc: $doc,
            access: Access::RecU64(|r| r.$($path)+, |r, v| r.$($path)+ = v),
        }
    };
}

const T: Field = rec_f64!("t", "s", "Controller time since the start of the run", time);
const TICK: Field = rec_u64!("tick", "", "Tick number from 0", tick);

static REFERENCES: [Field; 8] = [
    T,
    TICK,
    rec_f64!(
        "vertical_left",
        "N",
        "Vertical force reference, left actuator",
        references[0]
    ),
    rec_f64!(
        "vertical_right",
        "N",
        "Vertical force reference, right actuator",
        references[1]
    ),
    rec_f64!("lateral", "N", "Lateral force reference", references[2]),
    rec_f64!(
        "yaw",
        "rad",
        "Yaw angle reference of the half-bogie",
        references[3]
    ),
    rec_f64!(
        "speed",
        "m/s",
        "Roller surface speed reference",
        references[4]
    ),
    rec_f64!(
        "speed_difference",
        "m/s",
        "Roller surface-speed difference reference (right minus left)",
        references[5]
    ),
];

static COMMANDS: [Field; 8] = [
    T,
    TICK,
    rec_f64!(
        "vertical_left_current",
        "A",
        "Servo-valve current, left vertical actuator",
        commands.vertical_left_current
    ),
    rec_f64!(
        "vertical_right_current",
        "A",
        "Servo-valve current, right vertical actuator",
        commands.vertical_right_current
    ),
    rec_f64!(
        "lateral_current",
        "A",
        "Servo-valve current, lateral actuator",
        commands.lateral_current
    ),
    rec_f64!(
        "yaw_torque",
        "N m",
        "Yaw module moment",
        commands.yaw_torque
    ),
    rec_f64!(
        "traction_torque",
        "N m",
        "Traction motor torque",
        commands.traction_torque
    ),
    rec_f64!(
        "differential_torque",
        "N m",
        "Differential gear secondary motor torque",
        commands.differential_torque
    ),
];

static FEEDBACK: [Field; 17] = [
    T,
    TICK,
    rec_f64!(
        "plant_time",
        "s",
        "Plant time at the end of the step",
        feedback.time
    ),
    rec_f64!(
        "vertical_left_force",
        "N",
        "Load cell, left vertical actuator",
        feedback.vertical_left_force
    ),
    rec_f64!(
        "vertical_right_force",
        "N",
        "Load cell, right vertical actuator",
        feedback.vertical_right_force
    ),
    rec_f64!(
        "lateral_force",
        "N",
        "Load cell, lateral actuator",
        feedback.lateral_force
    ),
    rec_f64!(
        "vertical_left_stroke",
        "m",
        "Stroke from mid-stroke, left vertical actuator",
        feedback.vertical_left_stroke
    ),
    rec_f64!(
        "vertical_right_stroke",
        "m",
        "Stroke from mid-stroke, right vertical actuator",
        feedback.vertical_right_stroke
    ),
    rec_f64!(
        "lateral_stroke",
        "m",
        "Stroke from mid-stroke, lateral actuator",
        feedback.lateral_stroke
    ),
    rec_f64!("yaw", "rad", "Yaw encoder of the half-bogie", feedback.yaw),
    rec_f64!(
        "roller_left_speed",
        "rad/s",
        "Angular speed, left roller",
        feedback.roller_left_speed
    ),
    rec_f64!(
        "roller_right_speed",
        "rad/s",
        "Angular speed, right roller",
        feedback.roller_right_speed
    ),
    rec_f64!("speed", "m/s", "Mean roller surface speed", feedback.speed),
    rec_f64!(
        "speed_difference",
        "m/s",
        "Roller surface-speed difference (right minus left)",
        feedback.speed_difference
    ),
    rec_f64!(
        "wheelset_speed",
        "rad/s",
        "Wheelset spin about its axle",
        feedback.wheelset_speed
    ),
    rec_f64!(
        "wheelset_lateral",
        "m",
        "Wheelset lateral displacement (towards the right roller)",
        feedback.wheelset_lateral
    ),
    rec_f64!(
        "wheelset_yaw",
        "rad",
        "Wheelset yaw (angle of attack)",
        feedback.wheelset_yaw
    ),
];

static CONTACT_FORCES: [Field; 8] = [
    T,
    TICK,
    rec_f64!(
        "vertical_left",
        "N",
        "Vertical contact force, left wheel",
        feedback.contact.vertical_left
    ),
    rec_f64!(
        "vertical_right",
        "N",
        "Vertical contact force, right wheel",
        feedback.contact.vertical_right
    ),
    rec_f64!(
        "lateral_left",
        "N",
        "Lateral contact force, left wheel",
        feedback.contact.lateral_left
    ),
    rec_f64!(
        "lateral_right",
        "N",
        "Lateral contact force, right wheel",
        feedback.contact.lateral_right
    ),
    rec_f64!(
        "longitudinal_left",
        "N",
        "Longitudinal contact force, left wheel",
        feedback.contact.longitudinal_left
    ),
    rec_f64!(
        "longitudinal_right",
        "N",
        "Longitudinal contact force, right wheel",
        feedback.contact.longitudinal_right
    ),
];

static STATE: [Field; 4] = [
    T,
    TICK,
    Field {
        name: "state",
        unit: "",
        kind: FieldKind::Integer,
        doc: "Controller state code",
        access: Access::StateCode,
    },
    Field {
        name: "state_name",
        unit: "",
        kind: FieldKind::Text,
        doc: "Controller state name",
        access: Access::StateName,
    },
];

static TIMING: [Field; 4] = [
    T,
    TICK,
    rec_u64!(
        "wake_latency_ns",
        "ns",
        "Wake-up delay after the absolute deadline",
        wake_latency_ns
    ),
    rec_u64!("compute_ns", "ns", "Wake-up to commands sent", compute_ns),
];

static EVENTS: [Field; 7] = [
    Field {
        name: "t",
        unit: "s",
        kind: FieldKind::Float,
        doc: "Controller time since the start of the run",
        access: Access::EvF64(|e| e.time, |e, v| e.time = v),
    },
    Field {
        name: "tick",
        unit: "",
        kind: FieldKind::Integer,
        doc: "Tick during which it happened",
        access: Access::EvU64(|e| e.tick, |e, v| e.tick = v),
    },
    Field {
        name: "kind",
        unit: "",
        kind: FieldKind::Text,
        doc: "mode_change, warning, alarm, stop, e_stop, operator_command or backend",
        access: Access::EvKind,
    },
    Field {
        name: "code",
        unit: "",
        kind: FieldKind::Integer,
        doc: "Code whose meaning the kind sets",
        access: Access::EvU64(|e| u64::from(e.code), |e, v| e.code = v as u16),
    },
    Field {
        name: "a",
        unit: "",
        kind: FieldKind::Float,
        doc: "First value (SI units), e.g. the measured value",
        access: Access::EvF64(|e| e.a, |e, v| e.a = v),
    },
    Field {
        name: "b",
        unit: "",
        kind: FieldKind::Float,
        doc: "Second value (SI units), e.g. the threshold",
        access: Access::EvF64(|e| e.b, |e, v| e.b = v),
    },
    Field {
        name: "text",
        unit: "",
        kind: FieldKind::Text,
        doc: "Short text (at most 63 bytes)",
        access: Access::EvText,
    },
];

impl LogChannel {
    pub const ALL: [LogChannel; 7] = [
        LogChannel::References,
        LogChannel::Commands,
        LogChannel::Feedback,
        LogChannel::ContactForces,
        LogChannel::State,
        LogChannel::Timing,
        LogChannel::Events,
    ];

    /// The channels every tick writes one message to.
    pub const PER_TICK: [LogChannel; 6] = [
        LogChannel::References,
        LogChannel::Commands,
        LogChannel::Feedback,
        LogChannel::ContactForces,
        LogChannel::State,
        LogChannel::Timing,
    ];

    /// Short name: `references`, `commands`, `feedback`, `contact_forces`, `state`, `timing`,
    /// `events` (also the CSV file stem and the plot selector prefix).
    pub fn name(self) -> &'static str {
        match self {
            LogChannel::References => "references",
            LogChannel::Commands => "commands",
            LogChannel::Feedback => "feedback",
            LogChannel::ContactForces => "contact_forces",
            LogChannel::State => "state",
            LogChannel::Timing => "timing",
            LogChannel::Events => "events",
        }
    }

    /// The MCAP topic: `/` and the name.
    pub fn topic(self) -> &'static str {
        match self {
            LogChannel::References => "/references",
            LogChannel::Commands => "/commands",
            LogChannel::Feedback => "/feedback",
            LogChannel::ContactForces => "/contact_forces",
            LogChannel::State => "/state",
            LogChannel::Timing => "/timing",
            LogChannel::Events => "/events",
        }
    }

    /// The MCAP schema name.
    pub fn schema_name(self) -> &'static str {
        match self {
            LogChannel::References => "rig.References",
            LogChannel::Commands => "rig.Commands",
            LogChannel::Feedback => "rig.Feedback",
            LogChannel::ContactForces => "rig.ContactForces",
            LogChannel::State => "rig.State",
            LogChannel::Timing => "rig.Timing",
            LogChannel::Events => "rig.Event",
        }
    }

    pub fn doc(self) -> &'static str {
        match self {
            LogChannel::References => "References r_i(t) after the supervisor, SI units",
            LogChannel::Commands => "Commands u_i sent to the backend",
            LogChannel::Feedback => "Feedback y_i from the rig's sensors",
            LogChannel::ContactForces => "Wheel-roller contact forces (dynamometric wheelset)",
            LogChannel::State => "Controller state",
            LogChannel::Timing => "Tick timing",
            LogChannel::Events => {
                "Mode changes, warnings, alarms, stops, operator commands, backend events"
            }
        }
    }

    pub fn fields(self) -> &'static [Field] {
        match self {
            LogChannel::References => &REFERENCES,
            LogChannel::Commands => &COMMANDS,
            LogChannel::Feedback => &FEEDBACK,
            LogChannel::ContactForces => &CONTACT_FORCES,
            LogChannel::State => &STATE,
            LogChannel::Timing => &TIMING,
            LogChannel::Events => &EVENTS,
        }
    }

    pub fn field(self, name: &str) -> Option<&'static Field> {
        self.fields().iter().find(|f| f.name == name)
    }

    pub fn from_name(name: &str) -> Option<LogChannel> {
        Self::ALL.into_iter().find(|c| c.name() == name)
    }

    pub fn from_topic(topic: &str) -> Option<LogChannel> {
        Self::ALL.into_iter().find(|c| c.topic() == topic)
    }

    /// The channel's JSON Schema (draft 2020-12).
    pub fn json_schema(self) -> serde_json::Value {
        let mut properties = serde_json::Map::new();
        for f in self.fields() {
            let description = if f.unit.is_empty() {
                f.doc.to_string()
            } else {
                format!("{}, {}", f.doc, f.unit)
            };
            let prop = match f.kind {
                FieldKind::Float => serde_json::json!({
                    "type": "number",
                    "description": description,
                }),
                FieldKind::Integer => serde_json::json!({
                    "type": "integer",
                    "minimum": 0,
                    "description": description,
                }),
                FieldKind::Text => serde_json::json!({
                    "type": "string",
                    "description": description,
                }),
            };
            properties.insert(f.name.to_string(), prop);
        }
        let required: Vec<&str> = self.fields().iter().map(|f| f.name).collect();
        serde_json::json!({
            "$schema": "https://json-schema.org/draft/2020-12/schema",
            "title": self.schema_name(),
            "description": self.doc(),
            "type": "object",
            "properties": properties,
            "required": required,
        })
    }

    /// Field units as a JSON object text, for the MCAP channel metadata.
    pub(crate) fn units_json(self) -> String {
        let mut m = serde_json::Map::new();
        for f in self.fields() {
            m.insert(f.name.to_string(), serde_json::Value::from(f.unit));
        }
        serde_json::Value::Object(m).to_string()
    }
}

/// A decoded field value.
#[derive(Debug, Clone, PartialEq)]
pub enum Cell {
    Float(f64),
    Integer(u64),
    Text(String),
}

impl Cell {
    /// The value as a number (integers converted), or None for text.
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Cell::Float(v) => Some(*v),
            Cell::Integer(v) => Some(*v as f64),
            Cell::Text(_) => None,
        }
    }
}

impl std::fmt::Display for Cell {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            // Rust's f64 Display is the shortest text that reads back to the same bits.
            Cell::Float(v) => write!(f, "{v}"),
            Cell::Integer(v) => write!(f, "{v}"),
            Cell::Text(s) => f.write_str(s),
        }
    }
}

/// Appends `v` as a JSON number (or `null` when not finite).
fn push_f64(buf: &mut Vec<u8>, v: f64) {
    // serde_json writes finite f64 in the shortest round-trip form and non-finite as null;
    // writing into a Vec cannot fail.
    let _ = serde_json::to_writer(&mut *buf, &v);
}

fn push_str(buf: &mut Vec<u8>, s: &str) {
    let _ = serde_json::to_writer(&mut *buf, s);
}

fn push_u64(buf: &mut Vec<u8>, v: u64) {
    let _ = serde_json::to_writer(&mut *buf, &v);
}

/// Encodes one channel's message of a tick as a JSON object into `buf` (cleared first).
pub(crate) fn encode_record(channel: LogChannel, rec: &Record, buf: &mut Vec<u8>) {
    buf.clear();
    buf.push(b'{');
    for (i, f) in channel.fields().iter().enumerate() {
        if i > 0 {
            buf.push(b',');
        }
        buf.push(b'"');
        buf.extend_from_slice(f.name.as_bytes());
        buf.extend_from_slice(b"\":");
        match f.access {
            Access::RecF64(get, _) => push_f64(buf, get(rec)),
            Access::RecU64(get, _) => push_u64(buf, get(rec)),
            Access::StateCode => push_u64(buf, u64::from(rec.state.code())),
            Access::StateName => push_str(buf, rec.state.name()),
            // Event fields never appear in per-tick channels.
            Access::EvF64(..) | Access::EvU64(..) | Access::EvKind | Access::EvText => {
                buf.extend_from_slice(b"null")
            }
        }
    }
    buf.push(b'}');
}

/// Encodes an event as a JSON object into `buf` (cleared first).
pub(crate) fn encode_event(ev: &Event, buf: &mut Vec<u8>) {
    buf.clear();
    buf.push(b'{');
    for (i, f) in LogChannel::Events.fields().iter().enumerate() {
        if i > 0 {
            buf.push(b',');
        }
        buf.push(b'"');
        buf.extend_from_slice(f.name.as_bytes());
        buf.extend_from_slice(b"\":");
        match f.access {
            Access::EvF64(get, _) => push_f64(buf, get(ev)),
            Access::EvU64(get, _) => push_u64(buf, get(ev)),
            Access::EvKind => push_str(buf, ev.kind.name()),
            Access::EvText => push_str(buf, ev.text.as_str()),
            Access::RecF64(..) | Access::RecU64(..) | Access::StateCode | Access::StateName => {
                buf.extend_from_slice(b"null")
            }
        }
    }
    buf.push(b'}');
}

/// Decodes a JSON message of `channel` into its cells, in field order.
pub(crate) fn decode_cells(channel: LogChannel, data: &[u8]) -> Result<Vec<Cell>, String> {
    let value: serde_json::Value =
        serde_json::from_slice(data).map_err(|e| format!("not JSON: {e}"))?;
    let obj = value
        .as_object()
        .ok_or_else(|| "not a JSON object".to_string())?;
    let mut cells = Vec::with_capacity(channel.fields().len());
    for f in channel.fields() {
        let v = obj
            .get(f.name)
            .ok_or_else(|| format!("field `{}` missing", f.name))?;
        let cell = match f.kind {
            FieldKind::Float => match v {
                serde_json::Value::Null => Cell::Float(f64::NAN),
                _ => Cell::Float(
                    v.as_f64()
                        .ok_or_else(|| format!("field `{}`: not a number: {v}", f.name))?,
                ),
            },
            FieldKind::Integer => Cell::Integer(
                v.as_u64()
                    .ok_or_else(|| format!("field `{}`: not an unsigned integer: {v}", f.name))?,
            ),
            FieldKind::Text => Cell::Text(
                v.as_str()
                    .ok_or_else(|| format!("field `{}`: not a string: {v}", f.name))?
                    .to_string(),
            ),
        };
        cells.push(cell);
    }
    Ok(cells)
}

/// Sets the fields of `rec` that `channel` carries from its decoded cells.
pub(crate) fn apply_cells(
    channel: LogChannel,
    cells: &[Cell],
    rec: &mut Record,
) -> Result<(), String> {
    for (f, c) in channel.fields().iter().zip(cells) {
        match (f.access, c) {
            (Access::RecF64(_, set), Cell::Float(v)) => set(rec, *v),
            (Access::RecU64(_, set), Cell::Integer(v)) => set(rec, *v),
            (Access::StateCode, Cell::Integer(v)) => {
                rec.state = u8::try_from(*v)
                    .ok()
                    .and_then(ControllerState::from_code)
                    .ok_or_else(|| format!("unknown controller state code {v}"))?;
            }
            (Access::StateName, Cell::Text(_)) => {}
            _ => return Err(format!("field `{}` has the wrong type", f.name)),
        }
    }
    Ok(())
}

/// Builds an event from its decoded cells.
pub(crate) fn event_from_cells(cells: &[Cell]) -> Result<Event, String> {
    let mut ev = Event::default();
    for (f, c) in LogChannel::Events.fields().iter().zip(cells) {
        match (f.access, c) {
            (Access::EvF64(_, set), Cell::Float(v)) => set(&mut ev, *v),
            (Access::EvU64(_, set), Cell::Integer(v)) => {
                if f.name == "code" && *v > u64::from(u16::MAX) {
                    return Err(format!("event code {v} out of range"));
                }
                set(&mut ev, *v)
            }
            (Access::EvKind, Cell::Text(s)) => {
                ev.kind =
                    EventKind::from_name(s).ok_or_else(|| format!("unknown event kind `{s}`"))?;
            }
            (Access::EvText, Cell::Text(s)) => ev.text = EventText::new(s),
            _ => return Err(format!("field `{}` has the wrong type", f.name)),
        }
    }
    Ok(ev)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rig_config::Channel;

    #[test]
    fn reference_fields_follow_the_channel_order_and_units() {
        let f = LogChannel::References.fields();
        for c in Channel::ALL {
            let field = &f[2 + c.index()];
            assert_eq!(field.name, c.name());
            assert_eq!(field.unit, c.quantity().si_unit());
        }
    }

    #[test]
    fn names_are_unique_per_channel_and_channels_round_trip() {
        for ch in LogChannel::ALL {
            let names: std::collections::BTreeSet<_> = ch.fields().iter().map(|f| f.name).collect();
            assert_eq!(names.len(), ch.fields().len(), "{}", ch.name());
            assert_eq!(LogChannel::from_name(ch.name()), Some(ch));
            assert_eq!(LogChannel::from_topic(ch.topic()), Some(ch));
            let schema = ch.json_schema();
            assert_eq!(
                schema["properties"].as_object().map(|p| p.len()),
                Some(ch.fields().len())
            );
        }
    }

    /// Every f64 and u64 of a record reaches some channel and comes back (no field forgotten
    /// in the tables, no two fields aliasing one place).
    #[test]
    fn every_record_field_round_trips_through_the_tables() {
        let mut rec = Record {
            state: ControllerState::Stopping,
            ..Record::default()
        };
        // Distinct values in every slot: set each table field to its own number.
        let mut k = 1.0;
        for ch in LogChannel::PER_TICK {
            for f in ch.fields() {
                match f.access {
                    Access::RecF64(_, set) if f.name != "t" => {
                        set(&mut rec, k);
                        k += 1.0;
                    }
                    Access::RecU64(_, set) if f.name != "tick" => {
                        set(&mut rec, k as u64);
                        k += 1.0;
                    }
                    _ => {}
                }
            }
        }
        rec.time = 0.5;
        rec.tick = 7;
        let mut back = Record::default();
        let mut buf = Vec::new();
        for ch in LogChannel::PER_TICK {
            encode_record(ch, &rec, &mut buf);
            let cells = decode_cells(ch, &buf).unwrap();
            apply_cells(ch, &cells, &mut back).unwrap();
        }
        assert_eq!(back, rec);
        // 6 references + 6 commands + 15 feedback + 6 contact + 2 timing = 35 distinct slots.
        assert_eq!(k, 36.0);
        let f64_slots = 6 + 6 + 15 + 6;
        let size = std::mem::size_of::<rig_plant::plant::Measurements>()
            + std::mem::size_of::<rig_plant::plant::Commands>()
            + 6 * 8;
        assert_eq!(
            size,
            f64_slots * 8,
            "a Commands/Measurements field is not logged"
        );
    }

    #[test]
    fn events_round_trip() {
        let ev = Event::new(
            1.25,
            1250,
            EventKind::Alarm,
            3,
            -2.5e5,
            1e-300,
            "lateral \"force\"",
        );
        let mut buf = Vec::new();
        encode_event(&ev, &mut buf);
        let cells = decode_cells(LogChannel::Events, &buf).unwrap();
        assert_eq!(event_from_cells(&cells).unwrap(), ev);
    }
}
