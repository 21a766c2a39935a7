//! Command-line helpers shared by the offline tools and the nodes.

/// A value parser for a type named by one of `names` (its `FromStr`): `--help` lists the names
/// and a wrong one is refused with them.
pub fn one_of<T>(names: &'static [&'static str]) -> impl clap::builder::TypedValueParser<Value = T>
where
    T: std::str::FromStr<Err = String> + Clone + Send + Sync + 'static,
{
    use clap::builder::TypedValueParser;
    clap::builder::PossibleValuesParser::new(names).try_map(|s| s.parse::<T>())
}
