#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <sabiom/core/error.hpp>
#include <sabiom/render/plot.hpp>
#include <sstream>

namespace sabiom {

namespace {

constexpr std::array<const char*, 10> kColours = {"#1f77b4", "#ff7f0e", "#2ca02c", "#d62728",
                                                  "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
                                                  "#bcbd22", "#17becf"};

std::string escape(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (char c : s) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&apos;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

std::string num(double v) {
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.2f", v);
  std::string s = buf;
  if (s == "-0.00") s = "0.00";
  return s;
}

std::string tick_label(double v, double step) {
  const int decimals = std::max(0, static_cast<int>(-std::floor(std::log10(step) + 1e-9)));
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.*f", std::min(decimals, 12), v);
  std::string s = buf;
  if (s.size() > 1 && s[0] == '-' && s.find_first_not_of("-0.") == std::string::npos) s.erase(0, 1);
  return s;
}

double panel_block(const PlotOptions& o) {
  return o.panel_top_px + o.panel_height_px + o.panel_bottom_px;
}

double title_band(const Figure& f, const PlotOptions& o) {
  return f.title.empty() ? 0 : o.title_px;
}

// The axis range: given ends are kept, missing ones come from the data widened to a tick.
void axis_range(const PlotAxis& axis, double data_lo, double data_hi, int max_ticks, double& lo,
                double& hi, std::vector<double>& ticks, const std::string& which) {
  if (!(data_lo <= data_hi)) {
    data_lo = 0;
    data_hi = 1;
  }
  double want_lo = axis.min.value_or(data_lo), want_hi = axis.max.value_or(data_hi);
  if (axis.min && axis.max && !(want_lo < want_hi)) {
    std::ostringstream s;
    s << "plot: " << which << " axis range [" << want_lo << ", " << want_hi << "] is empty";
    throw Error(s.str());
  }
  if (axis.min && !axis.max && want_hi <= want_lo) want_hi = want_lo + 1;
  if (axis.max && !axis.min && want_lo >= want_hi) want_lo = want_hi - 1;
  const std::vector<double> t = nice_ticks(want_lo, want_hi, max_ticks);
  lo = axis.min ? *axis.min : t.front();
  hi = axis.max ? *axis.max : t.back();
  const double eps = 1e-9 * (hi - lo);
  ticks.clear();
  for (double v : t)
    if (v >= lo - eps && v <= hi + eps) ticks.push_back(v);
}

}  // namespace

std::string PlotAxis::title() const { return unit.empty() ? label : label + " [" + unit + "]"; }

std::vector<double> nice_ticks(double lo, double hi, int max_ticks) {
  max_ticks = std::max(max_ticks, 2);
  if (!std::isfinite(lo) || !std::isfinite(hi)) {
    lo = 0;
    hi = 1;
  }
  if (lo > hi) std::swap(lo, hi);
  if (hi - lo <= 1e-12 * std::max(std::abs(lo), std::abs(hi))) {
    const double d = lo == 0 ? 1 : 0.1 * std::abs(lo);
    lo -= d;
    hi += d;
  }
  const double raw = (hi - lo) / (max_ticks - 1);
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = 10 * mag;
  long first = 0, last = 0;
  for (double m : {1.0, 2.0, 5.0, 10.0, 20.0}) {
    step = m * mag;
    first = std::lround(std::floor(lo / step + 1e-9));
    last = std::lround(std::ceil(hi / step - 1e-9));
    if (last - first + 1 <= max_ticks) break;
  }
  std::vector<double> ticks;
  for (long k = first; k <= last; ++k) {
    double v = static_cast<double>(k) * step;
    if (std::abs(v) < 1e-12 * step) v = 0;
    ticks.push_back(v);
  }
  return ticks;
}

std::vector<PanelLayout> layout_figure(const Figure& figure, const PlotOptions& o) {
  std::vector<PanelLayout> out;
  const double top0 = title_band(figure, o);
  for (std::size_t p = 0; p < figure.panels.size(); ++p) {
    const PlotPanel& panel = figure.panels[p];
    PanelLayout l;
    l.left = o.margin_left_px;
    l.top = top0 + static_cast<double>(p) * panel_block(o) + o.panel_top_px;
    l.width = std::max(10.0, o.width_px - o.margin_left_px - o.margin_right_px);
    l.height = o.panel_height_px;
    double xlo = std::numeric_limits<double>::infinity(), xhi = -xlo, ylo = xlo, yhi = -xlo;
    for (const PlotSeries& s : panel.series) {
      if (s.x.size() != s.y.size()) {
        std::ostringstream m;
        m << "plot: series '" << s.name << "' has " << s.x.size() << " x values and " << s.y.size()
          << " y values";
        throw Error(m.str());
      }
      for (std::size_t i = 0; i < s.x.size(); ++i) {
        if (!std::isfinite(s.x[i])) continue;
        xlo = std::min(xlo, s.x[i]);
        xhi = std::max(xhi, s.x[i]);
        if (!std::isfinite(s.y[i])) continue;
        ylo = std::min(ylo, s.y[i]);
        yhi = std::max(yhi, s.y[i]);
      }
    }
    axis_range(panel.x, xlo, xhi, o.max_ticks, l.x_min, l.x_max, l.x_ticks, "x");
    axis_range(panel.y, ylo, yhi, o.max_ticks, l.y_min, l.y_max, l.y_ticks, "y");
    out.push_back(l);
  }
  return out;
}

double figure_height(const Figure& figure, const PlotOptions& o) {
  return title_band(figure, o) + static_cast<double>(figure.panels.size()) * panel_block(o) + 8;
}

namespace {

void svg_header(std::ostringstream& s, const Figure& figure, const PlotOptions& o, double W,
                double H) {
  const std::string fs = num(o.font_px);
  s << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
    << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << num(W) << "\" height=\"" << num(H)
    << "\" viewBox=\"0 0 " << num(W) << " " << num(H)
    << "\" font-family=\"DejaVu Sans, Helvetica, Arial, sans-serif\" font-size=\"" << fs << "\">\n";
  if (!figure.title.empty()) s << "<title>" << escape(figure.title) << "</title>\n";
  s << "<rect width=\"" << num(W) << "\" height=\"" << num(H) << "\" fill=\"white\"/>\n";
  if (!figure.title.empty())
    s << "<text class=\"figure-title\" x=\"" << num(W / 2) << "\" y=\"" << num(o.title_px * 0.7)
      << "\" text-anchor=\"middle\" font-size=\"" << num(o.font_px * 1.35)
      << "\" font-weight=\"bold\">" << escape(figure.title) << "</text>\n";
}

// A clip path per panel: the series stay inside their plot area.
void svg_clip_paths(std::ostringstream& s, const std::vector<PanelLayout>& layouts) {
  s << "<defs>\n";
  for (std::size_t p = 0; p < layouts.size(); ++p) {
    const PanelLayout& l = layouts[p];
    s << "<clipPath id=\"clip" << p << "\"><rect x=\"" << num(l.left) << "\" y=\"" << num(l.top)
      << "\" width=\"" << num(l.width) << "\" height=\"" << num(l.height) << "\"/></clipPath>\n";
  }
  s << "</defs>\n";
}

// Grid, ticks with labels and the axis titles.
void svg_axes(std::ostringstream& s, const PlotPanel& panel, const PanelLayout& l,
              const PlotOptions& o) {
  const double bottom = l.top + l.height, right = l.left + l.width;
  // Grid and ticks.
  const double xstep = l.x_ticks.size() > 1 ? l.x_ticks[1] - l.x_ticks[0] : l.x_max - l.x_min;
  const double ystep = l.y_ticks.size() > 1 ? l.y_ticks[1] - l.y_ticks[0] : l.y_max - l.y_min;
  s << "<g class=\"grid\" stroke=\"#e0e0e0\" stroke-width=\"1\">\n";
  for (double v : l.x_ticks)
    s << "<line x1=\"" << num(l.map_x(v)) << "\" y1=\"" << num(l.top) << "\" x2=\""
      << num(l.map_x(v)) << "\" y2=\"" << num(bottom) << "\"/>\n";
  for (double v : l.y_ticks)
    s << "<line x1=\"" << num(l.left) << "\" y1=\"" << num(l.map_y(v)) << "\" x2=\"" << num(right)
      << "\" y2=\"" << num(l.map_y(v)) << "\"/>\n";
  s << "</g>\n";
  s << "<g class=\"x-ticks\" text-anchor=\"middle\">\n";
  for (double v : l.x_ticks)
    s << "<line x1=\"" << num(l.map_x(v)) << "\" y1=\"" << num(bottom) << "\" x2=\""
      << num(l.map_x(v)) << "\" y2=\"" << num(bottom + 5) << "\" stroke=\"#333\"/><text x=\""
      << num(l.map_x(v)) << "\" y=\"" << num(bottom + 6 + o.font_px) << "\">"
      << tick_label(v, xstep) << "</text>\n";
  s << "</g>\n";
  s << "<g class=\"y-ticks\" text-anchor=\"end\">\n";
  for (double v : l.y_ticks)
    s << "<line x1=\"" << num(l.left - 5) << "\" y1=\"" << num(l.map_y(v)) << "\" x2=\""
      << num(l.left) << "\" y2=\"" << num(l.map_y(v)) << "\" stroke=\"#333\"/><text x=\""
      << num(l.left - 8) << "\" y=\"" << num(l.map_y(v) + 0.35 * o.font_px) << "\">"
      << tick_label(v, ystep) << "</text>\n";
  s << "</g>\n";
  s << "<text class=\"x-title\" x=\"" << num(l.left + l.width / 2) << "\" y=\""
    << num(bottom + 10 + 2.2 * o.font_px) << "\" text-anchor=\"middle\">" << escape(panel.x.title())
    << "</text>\n";
  const double ty_x = l.left - 8 - 4.2 * o.font_px, ty_y = l.top + l.height / 2;
  s << "<text class=\"y-title\" transform=\"translate(" << num(ty_x) << " " << num(ty_y)
    << ") rotate(-90)\" text-anchor=\"middle\">" << escape(panel.y.title()) << "</text>\n";
}

// A colour per series: its own, or the next of the palette.
std::vector<std::string> series_colours(const PlotPanel& panel) {
  std::vector<std::string> colours;
  int next_colour = 0;
  for (const PlotSeries& ser : panel.series)
    colours.push_back(!ser.color.empty()
                          ? ser.color
                          : kColours[static_cast<std::size_t>(next_colour++) % kColours.size()]);
  return colours;
}

// A polyline per run of finite points, clipped to panel `p`.
void svg_series(std::ostringstream& s, const PlotPanel& panel, const PanelLayout& l,
                const std::vector<std::string>& colours, std::size_t p) {
  for (std::size_t k = 0; k < panel.series.size(); ++k) {
    const PlotSeries& ser = panel.series[k];
    std::size_t i = 0;
    while (i < ser.x.size()) {
      while (i < ser.x.size() && !(std::isfinite(ser.x[i]) && std::isfinite(ser.y[i]))) ++i;
      if (i == ser.x.size()) break;
      s << "<polyline class=\"series\" data-series=\"" << escape(ser.name)
        << "\" fill=\"none\" stroke=\"" << escape(colours[k]) << "\" stroke-width=\"1.8\""
        << (ser.dashed ? " stroke-dasharray=\"6 4\"" : "") << " clip-path=\"url(#clip" << p
        << ")\" points=\"";
      bool first = true;
      for (; i < ser.x.size() && std::isfinite(ser.x[i]) && std::isfinite(ser.y[i]); ++i) {
        s << (first ? "" : " ") << num(l.map_x(ser.x[i])) << "," << num(l.map_y(ser.y[i]));
        first = false;
      }
      s << "\"/>\n";
    }
  }
}

void svg_legend(std::ostringstream& s, const PlotPanel& panel, const PanelLayout& l,
                const PlotOptions& o, const std::vector<std::string>& colours) {
  const double right = l.left + l.width;
  if (o.legend && !panel.series.empty()) {
    s << "<g class=\"legend\">\n";
    const double lx = right + 14, row = o.font_px * 1.45;
    for (std::size_t k = 0; k < panel.series.size(); ++k) {
      const double y = l.top + 8 + row * static_cast<double>(k);
      s << "<line x1=\"" << num(lx) << "\" y1=\"" << num(y) << "\" x2=\"" << num(lx + 26)
        << "\" y2=\"" << num(y) << "\" stroke=\"" << escape(colours[k]) << "\" stroke-width=\"2.2\""
        << (panel.series[k].dashed ? " stroke-dasharray=\"6 4\"" : "") << "/><text x=\""
        << num(lx + 32) << "\" y=\"" << num(y + 0.35 * o.font_px) << "\">"
        << escape(panel.series[k].name) << "</text>\n";
    }
    s << "</g>\n";
  }
}

void svg_panel(std::ostringstream& s, const PlotPanel& panel, const PanelLayout& l,
               const PlotOptions& o, std::size_t p) {
  s << "<g class=\"panel\">\n";
  if (!panel.title.empty())
    s << "<text class=\"panel-title\" x=\"" << num(l.left) << "\" y=\"" << num(l.top - 10)
      << "\" font-weight=\"bold\">" << escape(panel.title) << "</text>\n";
  svg_axes(s, panel, l, o);
  const std::vector<std::string> colours = series_colours(panel);
  svg_series(s, panel, l, colours, p);
  if (panel.series.empty())
    s << "<text x=\"" << num(l.left + l.width / 2) << "\" y=\"" << num(l.top + l.height / 2)
      << "\" text-anchor=\"middle\" fill=\"#888\">no data</text>\n";
  s << "<rect class=\"plot-area\" x=\"" << num(l.left) << "\" y=\"" << num(l.top) << "\" width=\""
    << num(l.width) << "\" height=\"" << num(l.height)
    << "\" fill=\"none\" stroke=\"#333\" stroke-width=\"1\"/>\n";
  svg_legend(s, panel, l, o, colours);
  s << "</g>\n";
}

}  // namespace

std::string to_svg(const Figure& figure, const PlotOptions& o) {
  const std::vector<PanelLayout> layouts = layout_figure(figure, o);
  const double W = o.width_px, H = figure_height(figure, o);
  std::ostringstream s;
  svg_header(s, figure, o, W, H);
  svg_clip_paths(s, layouts);
  for (std::size_t p = 0; p < layouts.size(); ++p) svg_panel(s, figure.panels[p], layouts[p], o, p);
  s << "</svg>\n";
  return s.str();
}

void write_svg(const std::string& path, const Figure& figure, const PlotOptions& options) {
  const std::string svg = to_svg(figure, options);
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw file_error(path, "cannot open for writing");
  out.write(svg.data(), static_cast<std::streamsize>(svg.size()));
  out.close();
  if (!out) throw file_error(path, "cannot write");
}

}  // namespace sabiom
