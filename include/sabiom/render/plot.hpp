// Line plots as SVG: a figure of panels stacked top to bottom, each with named series over a
// shared kind of x axis (time), axes with ticks and labels in units, a legend and titles. Used by
// `sabiom plot` for muscle forces and landmark displacements over time.
#pragma once

#include <optional>
#include <string>
#include <vector>

namespace sabiom {

struct PlotSeries {
  std::string name;          // legend entry
  std::vector<double> x, y;  // the same length; a non-finite y breaks the line
  std::string color;         // an SVG colour ("#1f77b4"); empty: the next default colour
  bool dashed = false;
};

struct PlotAxis {
  std::string label;               // "time"
  std::string unit;                // "s", "N", "mm"; empty: none shown
  std::optional<double> min, max;  // the range; each missing end comes from the data, widened
                                   // to a tick
  [[nodiscard]] std::string title() const;  // "time [s]"
};

struct PlotPanel {
  std::string title;
  PlotAxis x{"time", "s", {}, {}};
  PlotAxis y;
  std::vector<PlotSeries> series;
};

struct Figure {
  std::string title;
  std::vector<PlotPanel> panels;
};

struct PlotOptions {
  double width_px = 860;         // of the whole figure
  double panel_height_px = 260;  // of each panel's plotting area
  double margin_left_px = 76;    // room for the y tick labels and title
  double margin_right_px = 230;  // room for the legend
  double panel_top_px = 30;      // above each plotting area (the panel title)
  double panel_bottom_px = 50;   // below each plotting area (x ticks and title)
  double title_px = 36;          // the figure title's band (none without a title)
  double font_px = 13;
  int max_ticks = 8;  // ticks per axis at most
  bool legend = true;
};

// Where a panel lands in the figure (SVG user units = pixels, y down) and its axis ranges.
struct PanelLayout {
  double left = 0, top = 0, width = 0, height = 0;  // the plotting area
  double x_min = 0, x_max = 1, y_min = 0, y_max = 1;
  std::vector<double> x_ticks, y_ticks;
  [[nodiscard]] double map_x(double x) const {
    return left + (x - x_min) / (x_max - x_min) * width;
  }
  [[nodiscard]] double map_y(double y) const {
    return top + height - (y - y_min) / (y_max - y_min) * height;
  }
};

// Ticks at 1, 2 or 5 x 10^k covering [lo, hi] with at most `max_ticks` of them; the first and last
// lie at or outside the range (a degenerate range is widened first).
[[nodiscard]] std::vector<double> nice_ticks(double lo, double hi, int max_ticks);

// The layout of each panel; throws sabiom::Error for a series whose x and y differ in length or an
// axis with min >= max.
[[nodiscard]] std::vector<PanelLayout> layout_figure(const Figure& figure,
                                                     const PlotOptions& options = {});
[[nodiscard]] double figure_height(const Figure& figure, const PlotOptions& options = {});

// The figure as an SVG document (deterministic: coordinates with two decimals).
[[nodiscard]] std::string to_svg(const Figure& figure, const PlotOptions& options = {});
// Writes to_svg() to `path`; throws sabiom::Error naming the file when it cannot be written.
void write_svg(const std::string& path, const Figure& figure, const PlotOptions& options = {});

}  // namespace sabiom
