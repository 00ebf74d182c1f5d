//! The flat spelling of a request's options: `name=value` pairs, as a CSV
//! upload's query string and the command line's `--option` carry them.
//!
//! Every reading option ([`RecordingOptions`]) and every fit option
//! ([`FitOverrides`]) is reached by its JSON name without a line of its own
//! here: the names come from the types' own field lists, and a value is
//! parsed as its field asks (a number, a boolean, a name; a list or the band
//! comma-separated). `height_m` and `mass_kg` together are `subject`. The
//! options that are objects (`start`, `fixed`, `body`) have no flat spelling.
//! So an option added to either type is spelled in the query and on the
//! command line by that addition alone.

use super::options::{FitOverrides, RecordingOptions, Subject};
use serde::de::{self, Deserialize, Deserializer, IntoDeserializer, Visitor};
use serde::forward_to_deserialize_any;
use std::cell::Cell;

/// A flat option that cannot be taken: its name and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{name}: {message}")]
pub struct FlatOptionError {
    /// The option's name as given.
    pub name: String,
    pub message: String,
}

/// Reading and fit options read from `name=value` pairs.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FlatOptions {
    pub reading: RecordingOptions,
    pub fit: FitOverrides,
}

impl FlatOptions {
    /// The options `pairs` name; each name once, every name known.
    pub fn parse<'a>(
        pairs: impl IntoIterator<Item = (&'a str, &'a str)>,
    ) -> Result<FlatOptions, FlatOptionError> {
        let reading_names = field_names::<RecordingOptions>();
        let fit_names = field_names::<FitOverrides>();
        let subject_names = field_names::<Subject>();
        let (mut reading, mut fit, mut subject) = (Vec::new(), Vec::new(), Vec::new());
        let mut seen: Vec<&str> = Vec::new();
        for (name, text) in pairs {
            if seen.contains(&name) {
                return Err(error(name, "given twice; give each option once"));
            }
            seen.push(name);
            let value = FlatValue::Text(text);
            if reading_names.contains(&name) {
                reading.push((name, value));
            } else if fit_names.contains(&name) {
                fit.push((name, value));
            } else if subject_names.contains(&name) {
                subject.push((name, value));
            } else {
                return Err(unknown(name, &[reading_names, fit_names, subject_names]));
            }
        }
        if !subject.is_empty() {
            if subject.len() != subject_names.len() {
                return Err(error(
                    subject[0].0,
                    &format!("give {} together, or none", subject_names.join(" and ")),
                ));
            }
            fit.push(("subject", FlatValue::Object(subject)));
        }
        Ok(FlatOptions {
            reading: from_pairs(reading)?,
            fit: from_pairs(fit)?,
        })
    }

    /// `base` with every option given here put over it (the command line:
    /// the flags, then `--option`).
    pub fn over(
        self,
        reading: &RecordingOptions,
        fit: &FitOverrides,
    ) -> Result<FlatOptions, FlatOptionError> {
        Ok(FlatOptions {
            reading: overlay(reading, &self.reading)?,
            fit: overlay(fit, &self.fit)?,
        })
    }

    /// The names that have a flat spelling, reading options first.
    pub fn names() -> Vec<&'static str> {
        let objects = ["start", "fixed", "body", "subject"];
        let fit = field_names::<FitOverrides>()
            .iter()
            .filter(|n| !objects.contains(n));
        let subject = field_names::<Subject>();
        field_names::<RecordingOptions>()
            .iter()
            .chain(fit)
            .chain(subject)
            .copied()
            .collect()
    }
}

/// `name=value` split at its first `=` (the command line's spelling).
pub fn split_flat_option(s: &str) -> Result<(&str, &str), String> {
    s.split_once('=')
        .map(|(n, v)| (n.trim(), v.trim()))
        .filter(|(n, _)| !n.is_empty())
        .ok_or_else(|| format!("'{s}' is not NAME=VALUE (e.g. lab_lowpass_order=8)"))
}

fn error(name: &str, message: &str) -> FlatOptionError {
    FlatOptionError {
        name: name.to_string(),
        message: message.to_string(),
    }
}

fn unknown(name: &str, groups: &[&[&str]]) -> FlatOptionError {
    let known: Vec<&str> = groups.iter().flat_map(|g| g.iter().copied()).collect();
    error(
        name,
        &format!("unknown option; the options are {}", known.join(", ")),
    )
}

/// `over`'s options set where `base` has them or not (JSON objects merged
/// one level deep: a set option replaces the base's).
fn overlay<T>(base: &T, over: &T) -> Result<T, FlatOptionError>
where
    T: serde::Serialize + serde::de::DeserializeOwned,
{
    let as_map = |t: &T| match serde_json::to_value(t) {
        Ok(serde_json::Value::Object(m)) => Ok(m),
        _ => Err(error("options", "cannot be merged")),
    };
    let mut merged = as_map(base)?;
    for (k, v) in as_map(over)? {
        if !v.is_null() {
            merged.insert(k, v);
        }
    }
    serde_json::from_value(serde_json::Value::Object(merged))
        .map_err(|e| error("options", &e.to_string()))
}

/// A type's field names as its derived `Deserialize` states them.
fn field_names<'de, T: Deserialize<'de>>() -> &'static [&'static str] {
    struct Introspect<'a>(&'a mut &'static [&'static str]);
    impl<'de> Deserializer<'de> for Introspect<'_> {
        type Error = de::value::Error;
        fn deserialize_any<V: Visitor<'de>>(self, _: V) -> Result<V::Value, Self::Error> {
            Err(de::Error::custom("not a struct"))
        }
        fn deserialize_struct<V: Visitor<'de>>(
            self,
            _: &'static str,
            fields: &'static [&'static str],
            _: V,
        ) -> Result<V::Value, Self::Error> {
            *self.0 = fields;
            Err(de::Error::custom("fields read"))
        }
        forward_to_deserialize_any! {
            bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string
            bytes byte_buf option unit unit_struct newtype_struct seq tuple
            tuple_struct map enum identifier ignored_any
        }
    }
    let mut fields: &'static [&'static str] = &[];
    let _ = T::deserialize(Introspect(&mut fields));
    fields
}

/// `T` from its flat pairs, an error naming the option that failed.
fn from_pairs<T: serde::de::DeserializeOwned>(
    pairs: Vec<(&str, FlatValue<'_>)>,
) -> Result<T, FlatOptionError> {
    let current = Cell::new("");
    T::deserialize(FlatMap {
        pairs: pairs.into_iter(),
        pending: None,
        current: &current,
    })
    .map_err(|e: de::value::Error| error(current.get(), &e.to_string()))
}

/// A flat value: text, or the pairs of an object formed from several names.
enum FlatValue<'a> {
    Text(&'a str),
    Object(Vec<(&'a str, FlatValue<'a>)>),
}

/// Pairs as a map, remembering the name being read (for errors).
struct FlatMap<'a, 'c> {
    pairs: std::vec::IntoIter<(&'a str, FlatValue<'a>)>,
    pending: Option<FlatValue<'a>>,
    current: &'c Cell<&'a str>,
}

impl<'de, 'a: 'de> Deserializer<'de> for FlatMap<'a, '_> {
    type Error = de::value::Error;
    fn deserialize_any<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
        v.visit_map(self)
    }
    fn deserialize_option<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
        v.visit_some(self)
    }
    forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string
        bytes byte_buf unit unit_struct newtype_struct seq tuple
        tuple_struct map struct enum identifier ignored_any
    }
}

impl<'de, 'a: 'de> de::MapAccess<'de> for FlatMap<'a, '_> {
    type Error = de::value::Error;
    fn next_key_seed<K: de::DeserializeSeed<'de>>(
        &mut self,
        seed: K,
    ) -> Result<Option<K::Value>, Self::Error> {
        let Some((name, value)) = self.pairs.next() else {
            return Ok(None);
        };
        self.current.set(name);
        self.pending = Some(value);
        seed.deserialize(name.into_deserializer()).map(Some)
    }
    fn next_value_seed<V: de::DeserializeSeed<'de>>(
        &mut self,
        seed: V,
    ) -> Result<V::Value, Self::Error> {
        match self.pending.take() {
            Some(FlatValue::Text(text)) => seed.deserialize(FlatText(text)),
            Some(FlatValue::Object(pairs)) => seed.deserialize(FlatMap {
                pairs: pairs.into_iter(),
                pending: None,
                current: self.current,
            }),
            None => Err(de::Error::custom("a value without a name")),
        }
    }
}

/// One value's text, parsed as the field asks.
struct FlatText<'a>(&'a str);

impl<'a> FlatText<'a> {
    /// A list's items: comma-separated, blanks dropped.
    fn items(&self) -> Vec<FlatText<'a>> {
        self.0
            .split(',')
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(FlatText)
            .collect()
    }

    fn number<T: std::str::FromStr>(&self, what: &str) -> Result<T, de::value::Error> {
        self.0
            .trim()
            .parse()
            .map_err(|_| de::Error::custom(format!("expected {what}, got '{}'", self.0)))
    }

    fn object(&self) -> de::value::Error {
        de::Error::custom("an object has no flat spelling: give it in a JSON body")
    }
}

macro_rules! parse_number {
    ($($method:ident $visit:ident $what:literal),* $(,)?) => {$(
        fn $method<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
            v.$visit(self.number($what)?)
        }
    )*};
}

impl<'de, 'a: 'de> Deserializer<'de> for FlatText<'a> {
    type Error = de::value::Error;
    fn deserialize_any<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
        v.visit_borrowed_str(self.0)
    }
    fn deserialize_bool<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
        match self.0.trim() {
            "true" => v.visit_bool(true),
            "false" => v.visit_bool(false),
            other => Err(de::Error::custom(format!(
                "expected true or false, got '{other}'"
            ))),
        }
    }
    parse_number! {
        deserialize_i8 visit_i8 "an integer", deserialize_i16 visit_i16 "an integer",
        deserialize_i32 visit_i32 "an integer", deserialize_i64 visit_i64 "an integer",
        deserialize_u8 visit_u8 "a whole number", deserialize_u16 visit_u16 "a whole number",
        deserialize_u32 visit_u32 "a whole number", deserialize_u64 visit_u64 "a whole number",
        deserialize_f32 visit_f32 "a number", deserialize_f64 visit_f64 "a number",
    }
    fn deserialize_option<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
        v.visit_some(self)
    }
    fn deserialize_newtype_struct<V: Visitor<'de>>(
        self,
        _: &'static str,
        v: V,
    ) -> Result<V::Value, Self::Error> {
        v.visit_newtype_struct(self)
    }
    fn deserialize_seq<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
        v.visit_seq(de::value::SeqDeserializer::new(self.items().into_iter()))
    }
    fn deserialize_tuple<V: Visitor<'de>>(self, len: usize, v: V) -> Result<V::Value, Self::Error> {
        let n = self.items().len();
        if n != len {
            return Err(de::Error::custom(format!(
                "expected {len} comma-separated values, got {n} in '{}'",
                self.0
            )));
        }
        self.deserialize_seq(v)
    }
    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _: &'static str,
        _: &'static [&'static str],
        v: V,
    ) -> Result<V::Value, Self::Error> {
        v.visit_enum(self.0.trim().into_deserializer())
    }
    fn deserialize_map<V: Visitor<'de>>(self, _: V) -> Result<V::Value, Self::Error> {
        Err(self.object())
    }
    fn deserialize_struct<V: Visitor<'de>>(
        self,
        _: &'static str,
        _: &'static [&'static str],
        _: V,
    ) -> Result<V::Value, Self::Error> {
        Err(self.object())
    }
    forward_to_deserialize_any! {
        i128 u128 char str string bytes byte_buf unit unit_struct
        tuple_struct identifier ignored_any
    }
}

impl<'de, 'a: 'de> IntoDeserializer<'de, de::value::Error> for FlatText<'a> {
    type Deserializer = Self;
    fn into_deserializer(self) -> Self {
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(raw: &str) -> Result<FlatOptions, FlatOptionError> {
        FlatOptions::parse(raw.split('&').filter_map(|p| p.split_once('=')))
    }

    fn unset(v: serde_json::Value) -> Vec<String> {
        let serde_json::Value::Object(m) = v else {
            panic!("not an object")
        };
        m.into_iter()
            .filter(|(_, v)| v.is_null())
            .map(|(k, _)| k)
            .collect()
    }

    /// Every option with a flat spelling reaches its field: a request that
    /// names each leaves unset only the options that are objects. An option
    /// added to `RecordingOptions` or `FitOverrides` fails here until this
    /// request names it.
    #[test]
    fn every_flat_name_sets_its_option() {
        let raw = "column=COPx&units=cm&time_units=ms&rate=100&fill_gaps=true&protocol=matched&segment_s=20\
            &lowpass_hz=5&detrend=mean&moment_units=Nmm&axis=ml&axes=y-ap&plate_origin_z_mm=-40&plate=2&plate_spacing_mm=200&columns=time,fx&board_size_mm=433,238&board_tare_s=3&board_offsets=1,2,3,4&board_gains=1,1,1,1&start_s=1&end_s=50&split_on=trial&split_threshold=2.5&split_baseline_s=2&age=33&sex=female&vision=closed&surface=foam&free=kp,kn&measures=RMS,MV&seed=3&duration_s=100&replicates=2&objective=relative\
            &profile_kn=false&max_evaluations=50&method=measures&engine=simulation&likelihood=whittle\
            &band_hz=0.1,4&lab_lowpass_hz=10&lab_lowpass_order=2&lab_lowpass_form=zero-lag&allow_unidentifiable=true&label=x\
            &height_m=1.7&mass_kg=70";
        let o = parse(raw).unwrap();
        assert_eq!(
            unset(serde_json::to_value(&o.reading).unwrap()),
            Vec::<String>::new()
        );
        assert_eq!(
            unset(serde_json::to_value(&o.fit).unwrap()),
            ["fixed", "start", "body"].map(String::from).to_vec()
        );
        assert_eq!(o.fit.band_hz, Some([0.1, 4.0]));
        assert_eq!(o.fit.free.as_ref().map(Vec::len), Some(2));
        assert_eq!(
            o.fit.subject,
            Some(Subject {
                height_m: 1.7,
                mass_kg: 70.0
            })
        );
        assert_eq!(o.reading.rate, Some(100.0));
        assert_eq!(o.reading.axis, Some(crate::recording::Axis::Ml));
        assert_eq!(o.reading.vision, Some(crate::norms::Vision::Closed));
        assert_eq!(o.reading.age, Some(33.0));
        let names = FlatOptions::names();
        assert_eq!(names.len(), raw.matches('=').count());
    }

    /// `free=…,tau2` gives τ₂ a positive start (the search moves its log);
    /// a fit that leaves it fixed keeps the preset's 0.
    #[test]
    fn a_free_second_pole_starts_where_the_firm_trials_put_it() {
        let limits = crate::request::FitLimits::unbounded();
        let free = parse("free=kp,kd,delay,kn,tau2").unwrap();
        let opts = free.fit.resolve(true, &limits).unwrap();
        assert_eq!(opts.start.tau2, crate::model::TAU2_START_S);
        assert!(opts.free.contains(&crate::model::ParamName::Tau2));
        let fixed = parse("free=kp,kd,delay,kn").unwrap();
        assert_eq!(fixed.fit.resolve(true, &limits).unwrap().start.tau2, 0.0);
    }

    /// A reading option's and a fit option's names never coincide (the
    /// flat spelling could not tell them apart).
    #[test]
    fn reading_and_fit_names_are_disjoint() {
        let reading = field_names::<RecordingOptions>();
        for n in field_names::<FitOverrides>() {
            assert!(!reading.contains(n), "{n} is both");
        }
        assert!(!reading.is_empty());
    }

    #[test]
    fn bad_values_name_their_option() {
        let e = parse("seed=3&rate=fast").unwrap_err();
        assert_eq!(e.name, "rate");
        assert!(e.message.contains("expected a number, got 'fast'"), "{e}");
        let e = parse("seed=-1").unwrap_err();
        assert_eq!(e.name, "seed");
        let e = parse("band_hz=0.1").unwrap_err();
        assert!(
            e.message.contains("expected 2 comma-separated values"),
            "{e}"
        );
        let e = parse("method=bayes").unwrap_err();
        assert_eq!(e.name, "method");
        assert!(e.message.contains("spectral"), "{e}");
        let e = parse("free=kp,xx").unwrap_err();
        assert_eq!(e.name, "free");
        let e = parse("fill_gaps=yes").unwrap_err();
        assert!(e.message.contains("true or false"), "{e}");
    }

    #[test]
    fn names_are_known_once_and_objects_refused() {
        let e = parse("colour=red").unwrap_err();
        assert!(e.message.contains("unknown option") && e.message.contains("column"));
        let e = parse("seed=1&seed=2").unwrap_err();
        assert!(e.message.contains("twice"));
        let e = parse("height_m=1.7").unwrap_err();
        assert!(e.message.contains("together"), "{e}");
        let e = parse("start=1").unwrap_err();
        assert_eq!(e.name, "start");
        assert!(e.message.contains("JSON body"), "{e}");
        let e = parse("height_m=tall&mass_kg=70").unwrap_err();
        assert_eq!(e.name, "height_m");
    }

    #[test]
    fn the_command_lines_options_go_over_its_flags() {
        let flags = FitOverrides {
            seed: Some(1),
            label: Some("a".into()),
            ..FitOverrides::default()
        };
        let o = parse("seed=7&column=2")
            .unwrap()
            .over(&RecordingOptions::default(), &flags)
            .unwrap();
        assert_eq!(o.fit.seed, Some(7));
        assert_eq!(o.fit.label.as_deref(), Some("a"));
        assert_eq!(o.reading.column.as_deref(), Some("2"));
        assert_eq!(split_flat_option("a = b=c"), Ok(("a", "b=c")));
        assert!(split_flat_option("=b").is_err());
    }
}
