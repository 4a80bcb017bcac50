// Run in a copy of the report page by host/tests/report/plans.rs: measures each chart (SVG) as
// the browser lays it out and writes the findings as JSON into a `pre` element with the id `probe`, which
// `chromium --dump-dom` returns.
//
// A chart is plotters' SVG, in the order the report draws it: the background, the legend (its
// marks and names, drawn first, in the strip right of the plot), the caption (the one centred
// text), the mesh (grid <line>s and the black axis <polyline>s), the labels, then the data. So
// the legend is what comes before the first mesh element; the data is every coloured shape
// after it; the frame is where the axes are: the longest vertical black polyline (the Y axis:
// its x, its top and bottom) and the longest horizontal one (the X axis: its right end).
window.addEventListener('load', () => {
  const coloured = (e) => {
    const c = [e.getAttribute('stroke'), e.getAttribute('fill')].find((x) => x && x !== 'none');
    return c && !/^#(000000|ffffff)$/i.test(c);
  };
  const isAxis = (e) => e.tagName === 'polyline' && e.getAttribute('stroke') === '#000000';
  const measure = (svg) => {
    const els = [...svg.querySelectorAll('*')];
    const caption = els.find((e) => e.tagName === 'text' && e.getAttribute('text-anchor') === 'middle');
    const mesh = els.findIndex((e) => e.tagName === 'line' || isAxis(e));
    const background = (e) => e.tagName === 'rect' && e.getAttribute('width') === svg.getAttribute('width');
    const legend = els.slice(0, Math.max(mesh, 0)).filter((e) => e !== caption && !background(e));
    let [x0, y0, x1, y1] = [Infinity, Infinity, -Infinity, -Infinity];
    let [vertical, horizontal] = [0, 0];
    for (const a of els.filter(isAxis)) {
      const p = [...a.points];
      const [s, t] = [p[0], p[p.length - 1]];
      if (s.x === t.x && Math.abs(t.y - s.y) > vertical) {
        vertical = Math.abs(t.y - s.y);
        x0 = s.x;
        y0 = Math.min(s.y, t.y);
        y1 = Math.max(y1, s.y, t.y);
      }
      if (s.y === t.y && Math.abs(t.x - s.x) > horizontal) {
        horizontal = Math.abs(t.x - s.x);
        x1 = Math.max(s.x, t.x);
        y1 = Math.max(y1, s.y);
      }
    }
    const shapes = ['polyline', 'circle', 'rect', 'path'];
    const data = els.slice(mesh + 1).filter((e) => shapes.includes(e.tagName) && coloured(e));
    const points = [];
    for (const e of data) {
      if (e.tagName === 'polyline') {
        for (const p of e.points) points.push([p.x, p.y]);
      } else if (e.tagName === 'circle') {
        points.push([+e.getAttribute('cx'), +e.getAttribute('cy')]);
      } else {
        const b = e.getBBox();
        points.push([b.x, b.y], [b.x + b.width, b.y + b.height]);
      }
    }
    const tol = 1.5;
    const outside = points.filter(([x, y]) => x < x0 - tol || x > x1 + tol || y < y0 - tol || y > y1 + tol);
    const boxes = legend.map((e) => e.getBBox());
    const on = ([x, y], b) => x >= b.x - 1 && x <= b.x + b.width + 1 && y >= b.y - 1 && y <= b.y + b.height + 1;
    const overlap = points.filter((p) => boxes.some((b) => on(p, b)));
    return {
      title: caption ? caption.textContent.trim() : '',
      data: data.length,
      points: points.length,
      legend: legend.length,
      marks: legend.filter((e) => e.tagName !== 'text').length,
      outside: outside.length,
      overlap: overlap.length,
      frame: [x0, y0, x1, y1],
    };
  };
  const p = document.createElement('pre');
  p.id = 'probe';
  p.textContent = JSON.stringify([...document.querySelectorAll('svg')].map(measure));
  document.body.appendChild(p);
});
