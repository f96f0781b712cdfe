//! The integrator request and Mitsuba's `moment` wrapper.

use super::*;

impl<'a> Builder<'a> {
    // ---------------------------------------------------------------- integrator

    /// The integrator request: its name and parameters as strings, interpreted (and checked for
    /// unknown names and bad values) by `Integrator::from_spec`. Mitsuba's `moment` wrapper
    /// (which only adds second-moment channels) is unwrapped to the integrator it nests.
    pub(super) fn integrator(&mut self, node: &Node) -> Result<IntegratorSpec, LoadError> {
        if node.plugin == "moment" {
            let kids = node.children_with_tag(Tag::Integrator);
            let inner = match kids.as_slice() {
                [one] => self.integrator(one)?,
                _ => return Err(node.error("moment: expected exactly one nested integrator")),
            };
            node.finish()?;
            return Ok(inner);
        }
        let mut spec = IntegratorSpec {
            name: node.plugin.clone(),
            location: node.loc.clone(),
            params: Default::default(),
        };
        let names: Vec<String> = node.property_names().map(str::to_string).collect();
        for name in names {
            let text = match node.value(&name) {
                Some(Value::Integer(i)) => i.to_string(),
                Some(Value::Float(f)) => f.to_string(),
                Some(Value::Boolean(b)) => b.to_string(),
                Some(Value::String(s)) => s.clone(),
                Some(other) => {
                    return Err(LoadError::at(
                        node.prop_loc(&name),
                        format!(
                            "integrator parameter '{name}': unexpected {} value",
                            other.kind()
                        ),
                    ))
                }
                None => continue,
            };
            spec.params.insert(name, text);
        }
        if let Some(child) = node.children().next() {
            return Err(child.error(format!(
                "integrator '{}' takes no nested objects",
                node.plugin
            )));
        }
        node.finish()?;
        Ok(spec)
    }
}
