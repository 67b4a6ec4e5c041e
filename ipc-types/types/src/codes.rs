//! Enumerations whose values cross a process boundary as a one-byte code and appear in files and logs by name.
//!
//! Every such enumeration lists each value once, with its code and its name, in [`coded_enum!`]: the code and the
//! name cannot drift apart between `code`, `from_code` and `name`, and a value added is in `ALL` at once. Codes are
//! part of the interface (docs/wire.md, docs/codes.md): never renumber one.

/// Declares a field-less enum with one wire code and one name per value, and `ALL`, `code`, `from_code`, `name`
/// and `Display` (the name). `from_code` is `None` for a code no value has.
#[macro_export]
macro_rules! coded_enum {
    (
        $(#[$meta:meta])*
        $vis:vis enum $name:ident: $repr:ty {
            $( $(#[$value_meta:meta])* $value:ident = $code:literal as $text:literal, )+
        }
    ) => {
        $(#[$meta])*
        $vis enum $name {
            $( $(#[$value_meta])* $value, )+
        }

        impl $name {
            /// Every value, in the order the declaration lists them.
            pub const ALL: [$name; [$($text),+].len()] = [$($name::$value),+];

            /// The value's wire code.
            pub fn code(self) -> $repr {
                match self {
                    $( $name::$value => $code, )+
                }
            }

            /// The value of a wire code; `None` for a code no value has.
            pub fn from_code(code: $repr) -> Option<$name> {
                match code {
                    $( $code => Some($name::$value), )+
                    _ => None,
                }
            }

            /// The value's name in files, logs and messages.
            pub fn name(self) -> &'static str {
                match self {
                    $( $name::$value => $text, )+
                }
            }
        }

        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.name())
            }
        }
    };
}

#[cfg(test)]
mod tests {
    coded_enum! {
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        enum Colour: u8 {
            Red = 0 as "red",
            /// Codes need not be consecutive.
            Green = 7 as "green",
        }
    }

    #[test]
    fn each_value_has_its_code_and_name_and_no_other_code_names_a_value() {
        assert_eq!(Colour::ALL, [Colour::Red, Colour::Green]);
        for value in Colour::ALL {
            assert_eq!(Colour::from_code(value.code()), Some(value));
        }
        assert_eq!(Colour::Green.code(), 7);
        assert_eq!(Colour::Green.to_string(), "green");
        assert_eq!((0..=u8::MAX).filter_map(Colour::from_code).count(), 2);
    }
}
