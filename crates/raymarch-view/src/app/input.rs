//! Camera controls: the mouse (orbit, pan, zoom), the keys held to fly,
//! and the keys that toggle settings (the list is [`crate::CONTROLS`]).

use super::App;
use crate::controls;
use glam::Vec3;
use raymarch::accel::AccelKind;
use std::collections::HashSet;
use winit::event::{ElementState, MouseButton, MouseScrollDelta, WindowEvent};
use winit::event_loop::ActiveEventLoop;
use winit::keyboard::{KeyCode, PhysicalKey};

/// Buttons and keys held, and where the cursor was.
#[derive(Default)]
pub(super) struct Input {
    pub(super) left: bool,
    pub(super) right: bool,
    pub(super) cursor: Option<(f64, f64)>,
    pub(super) held: HashSet<KeyCode>,
    pub(super) shift: bool,
}

impl App {
    /// The mouse and the keyboard: drags orbit and pan, the wheel zooms,
    /// keys are held (flying) or pressed (the toggles).
    pub(super) fn input_event(&mut self, el: &ActiveEventLoop, event: WindowEvent) {
        match event {
            WindowEvent::ModifiersChanged(m) => self.input.shift = m.state().shift_key(),
            WindowEvent::MouseInput { state, button, .. } => {
                let down = state == ElementState::Pressed;
                match button {
                    MouseButton::Left => self.input.left = down,
                    MouseButton::Right => self.input.right = down,
                    _ => {}
                }
            }
            WindowEvent::CursorMoved { position, .. } => {
                let (x, y) = (position.x, position.y);
                if let Some((px, py)) = self.input.cursor {
                    let (dx, dy) = ((x - px) as f32, (y - py) as f32);
                    if self.input.left {
                        controls::orbit(&mut self.scene.camera, dx, dy);
                        self.dirty = true;
                    } else if self.input.right {
                        let (_, h) = self.size();
                        controls::pan(&mut self.scene.camera, dx, dy, h);
                        self.dirty = true;
                    }
                }
                self.input.cursor = Some((x, y));
            }
            WindowEvent::MouseWheel { delta, .. } => {
                let notches = match delta {
                    MouseScrollDelta::LineDelta(_, y) => y,
                    MouseScrollDelta::PixelDelta(p) => p.y as f32 / 40.0,
                };
                controls::zoom(&mut self.scene.camera, notches);
                self.dirty = true;
            }
            WindowEvent::KeyboardInput { event, .. } => {
                let PhysicalKey::Code(code) = event.physical_key else {
                    return;
                };
                if event.state == ElementState::Pressed {
                    self.input.held.insert(code);
                    if !event.repeat {
                        self.key(el, code);
                    }
                } else {
                    self.input.held.remove(&code);
                }
            }
            _ => {}
        }
    }

    pub(super) fn fly(&mut self, dt: f32) {
        let keys = [
            (KeyCode::KeyW, Vec3::Z),
            (KeyCode::KeyS, -Vec3::Z),
            (KeyCode::KeyD, Vec3::X),
            (KeyCode::KeyA, -Vec3::X),
            (KeyCode::KeyE, Vec3::Y),
            (KeyCode::KeyQ, -Vec3::Y),
        ];
        let dir: Vec3 = keys
            .iter()
            .filter(|(k, _)| self.input.held.contains(k))
            .map(|(_, d)| *d)
            .sum();
        if dir != Vec3::ZERO && dt > 0.0 {
            let c = &mut self.scene.camera;
            let speed = 0.5 * (c.position - c.look_at).length().max(0.1) * if self.input.shift { 4.0 } else { 1.0 };
            controls::fly(c, dir.normalize(), speed * dt);
            self.dirty = true;
        }
    }

    pub(super) fn key(&mut self, el: &ActiveEventLoop, code: KeyCode) {
        let accel = match code {
            KeyCode::Digit1 => Some(AccelKind::Naive),
            KeyCode::Digit2 => Some(AccelKind::Bvh),
            KeyCode::Digit3 => Some(AccelKind::Kdtree),
            KeyCode::Digit4 => Some(AccelKind::Cells),
            _ => None,
        };
        if let Some(a) = accel {
            self.accel = a;
            if let Err(e) = self.recompile() {
                self.note = Some(e);
            }
            return;
        }
        match code {
            KeyCode::Escape => el.exit(),
            KeyCode::KeyR => self.scene.camera = self.file_camera,
            KeyCode::KeyL => self.shadows = !self.shadows,
            KeyCode::KeyO => self.ao = !self.ao,
            KeyCode::KeyH => self.heat = !self.heat,
            KeyCode::F1 => self.overlay = !self.overlay,
            KeyCode::Space => self.playing = !self.playing,
            KeyCode::BracketLeft | KeyCode::BracketRight => {
                self.time += if code == KeyCode::BracketLeft { -1.0 } else { 1.0 } / 30.0;
                self.sdf.set_time(self.time);
            }
            KeyCode::F12 => return self.f12(),
            _ => return,
        }
        self.dirty = true;
    }
}
