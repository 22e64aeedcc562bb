//! Viewer scripts (`lumitex viewer --script FILE`): one action per line, run one per
//! shown frame, for recorded camera paths and for testing the viewer under a virtual
//! display. `#` starts a comment.
//!
//! ```text
//! frame 12            # time = 12 / fps, paused
//! orbit 30 -10        # degrees of yaw and pitch
//! zoom 0.8            # distance × 0.8
//! pan 0.1 0           # view heights right and up
//! light 45 0          # turn the lights (degrees of yaw and pitch)
//! wind 2 0.5          # amplitude and speed factors on the scene's warps
//! toggle silhouettes  # silhouettes, classes, untextured or hud
//! filter nearest      # nearest, uv, st or quadrilinear
//! lod full            # off, on or full
//! play | pause | step -3 | time 1.5 | reset | wait 0.5
//! drag on             # the actions after it move the view as a mouse's drag would
//! drag off            # (rendered smaller while moving); off ends the drag
//! screenshot shot.png # the offline render at this camera and time
//! grab window.png     # the frame the window shows, without the HUD
//! camera              # print the camera as a [camera] table
//! quit
//! ```

use std::path::{Path, PathBuf};

use super::{Action, Toggle};
use crate::error::{Error, Result};

/// Parses a script's text (`file` names it in errors, with the line).
pub fn parse(file: &Path, text: &str) -> Result<Vec<Action>> {
    let mut actions = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let words: Vec<&str> = line.split_whitespace().collect();
        let bad = |msg: String| Error::format(file, format!("line {}", n + 1), msg);
        let nums = |k: usize| -> Result<Vec<f32>> {
            let args = &words[1..];
            if args.len() != k {
                return Err(bad(format!(
                    "'{}' takes {k} number(s), got {}",
                    words[0],
                    args.len()
                )));
            }
            args.iter()
                .map(|a| match a.parse::<f32>() {
                    Ok(x) if x.is_finite() => Ok(x),
                    _ => Err(bad(format!("'{a}' is not a finite number"))),
                })
                .collect()
        };
        let word = || -> Result<&str> {
            match words.as_slice() {
                [_, w] => Ok(w),
                _ => Err(bad(format!("'{}' takes one word", words[0]))),
            }
        };
        let path = || word().map(PathBuf::from);
        let positive = |x: f32, what: &str| {
            if x > 0.0 {
                Ok(x)
            } else {
                Err(bad(format!("{what} must be positive, got {x}")))
            }
        };
        let action = match words[0] {
            "orbit" => nums(2).map(|v| Action::Orbit(v[0], v[1]))?,
            "pan" => nums(2).map(|v| Action::Pan(v[0], v[1]))?,
            "zoom" => Action::Zoom(positive(nums(1)?[0], "zoom")?),
            "light" => nums(2).map(|v| Action::TurnLight(v[0], v[1]))?,
            "wind" => {
                let v = nums(2)?;
                if v[0] < 0.0 {
                    return Err(bad(format!("wind amplitude must be ≥ 0, got {}", v[0])));
                }
                Action::SetWind(v[0], positive(v[1], "wind speed")?)
            }
            "time" => Action::SetTime(nums(1)?[0]),
            "frame" => {
                let f = nums(1)?[0];
                if f < 0.0 || f.fract() != 0.0 {
                    return Err(bad(format!("frame must be a whole number ≥ 0, got {f}")));
                }
                Action::SetFrame(f as u32)
            }
            "step" => {
                let f = nums(1)?[0];
                if f.fract() != 0.0 {
                    return Err(bad(format!("step must be a whole number, got {f}")));
                }
                Action::Step(f as i32)
            }
            "play" => Action::Play(true),
            "pause" => Action::Play(false),
            "reset" => Action::ResetCamera,
            "toggle" => Action::Toggle(match word()? {
                "silhouettes" => Toggle::Silhouettes,
                "classes" => Toggle::Classes,
                "untextured" => Toggle::Untextured,
                "hud" => Toggle::Hud,
                "fast" => Toggle::Fast,
                w => {
                    return Err(bad(format!(
                        "'{w}' is not silhouettes, classes, untextured, hud or fast"
                    )))
                }
            }),
            "filter" => Action::SetFilter(word()?.parse().map_err(|e: Error| bad(e.to_string()))?),
            "lod" => Action::SetLod(word()?.parse().map_err(|e: Error| bad(e.to_string()))?),
            "screenshot" => Action::Screenshot(Some(path()?)),
            "grab" => Action::Grab(path()?),
            "camera" => Action::PrintCamera,
            "wait" => Action::Wait(nums(1)?[0].max(0.0)),
            "drag" => Action::Drag(match word()? {
                "on" => true,
                "off" => false,
                w => return Err(bad(format!("'{w}' is not on or off"))),
            }),
            "quit" => Action::Quit,
            w => return Err(bad(format!("unknown action '{w}'"))),
        };
        actions.push(action);
    }
    Ok(actions)
}

/// Reads and parses a script file.
pub fn load(file: &Path) -> Result<Vec<Action>> {
    let text = std::fs::read_to_string(file).map_err(|e| Error::io(file, "reading", e))?;
    parse(file, &text)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lightfield::Filter;
    use crate::texture::Lod;

    #[test]
    fn every_action_parses() {
        let text = "frame 12\norbit 30 -10 # a comment\n\nzoom 0.8\npan 0.1 0\nlight 45 0\n\
                    wind 2 0.5\ntoggle silhouettes\nfilter nearest\nlod full\nplay\npause\n\
                    step -3\ntime 1.5\nreset\nwait 0.5\ndrag on\ndrag off\nscreenshot a.png\ngrab b.png\n\
                    camera\nquit";
        let a = parse(Path::new("s.txt"), text).unwrap();
        assert_eq!(
            a,
            vec![
                Action::SetFrame(12),
                Action::Orbit(30.0, -10.0),
                Action::Zoom(0.8),
                Action::Pan(0.1, 0.0),
                Action::TurnLight(45.0, 0.0),
                Action::SetWind(2.0, 0.5),
                Action::Toggle(Toggle::Silhouettes),
                Action::SetFilter(Filter::Nearest),
                Action::SetLod(Lod::Full),
                Action::Play(true),
                Action::Play(false),
                Action::Step(-3),
                Action::SetTime(1.5),
                Action::ResetCamera,
                Action::Wait(0.5),
                Action::Drag(true),
                Action::Drag(false),
                Action::Screenshot(Some("a.png".into())),
                Action::Grab("b.png".into()),
                Action::PrintCamera,
                Action::Quit,
            ]
        );
    }

    #[test]
    fn bad_lines_are_refused_with_file_and_line() {
        for (text, needle) in [
            ("orbit 1", "takes 2 number(s), got 1"),
            ("frame 1.5", "whole number"),
            ("zoom 0", "zoom must be positive"),
            ("zoom nan", "not a finite number"),
            ("wind -1 1", "amplitude must be ≥ 0"),
            ("toggle fur", "'fur' is not silhouettes"),
            ("drag maybe", "'maybe' is not on or off"),
            ("drag", "'drag' takes one word"),
            ("filter blurry", "blurry"),
            ("fly away", "unknown action 'fly'"),
            ("grab", "takes one word"),
        ] {
            let e = parse(Path::new("path.txt"), &format!("# first\n{text}"))
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("path.txt") && e.contains("line 2") && e.contains(needle),
                "{text}: {e}"
            );
        }
    }
}
