//! Colors shared by every picture partgrasp draws (Rerun recordings, object previews, the HTML report).

/// Distinct part colors (Okabe–Ito, color-blind safe), cycled.
pub const PART_COLORS: [[u8; 3]; 8] = [
    [230, 159, 0],
    [86, 180, 233],
    [0, 158, 115],
    [240, 228, 66],
    [0, 114, 178],
    [213, 94, 0],
    [204, 121, 167],
    [120, 120, 120],
];
