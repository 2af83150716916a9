// The script of every report page, inlined into each (finrocket_sim/report/html/document.py,
// `Page`): the pages are read from file:, where the content security policy allows only
// the page's own script and the plotting scripts beside the output tree.
//
// The tables sort on a header click from the start (`start`, run by
// the script at the end of the body). The plotting scripts (BokehJS: bokeh.min.js and
// bokeh-api.min.js, 1.4 MB, a few tenths of a second of the main thread to set themselves
// up) are loaded only once a plot comes into view (an IntersectionObserver; at once when
// the page opens with a plot in its window, e.g. at #plot3), so a page opens, reads and
// sorts without them; the plots in view are drawn first, one at a time,
// the others as they come into view. `draw` turns a plot's spec (`Page.plot`) into a
// BokehJS figure: lines with their dash, markers, histogram bars (binned in Python), heat
// maps over categories with their values, vertical marker lines, equal aspect, reversed
// axes; pan, box zoom, wheel zoom (once chosen in the toolbar), hover values and reset (the
// toolbar shows once the pointer is over the plot).
// The preview: BokehJS takes a few tenths of a second to set itself up here and then 55
// to 75 ms a figure (its layout, the measuring of its text, its painting: docs/report.md),
// so the plots of a page opened at them would be blank for about a second. So each plot
// that comes into view (those in the page's first window as its body ends) is painted at
// once by this script alone (`preview`: no library) from the same spec into a canvas of its
// figure's size: its lines, markers, bars and marker lines in the figure's colours, with
// round ticks on both axes as BokehJS's would be; the title and the legend are already
// the figure's own HTML (`shell`, built once for both). The interactive figure is drawn
// into the same box and the canvas removed once it has painted. Heat maps and axes over
// categories (palettes and factors of BokehJS's) keep their placeholder until then.
// `finrocketPage.drawAll()` loads them at once and draws every plot in page order (the
// tests, the benchmark and the screenshots); document.body.dataset.ready is set once every
// plot is drawn, or at once on a page without plots. Performance marks:
// "plot-script-requested", "view-previews" (the previews of the first window on screen:
// the task after their frame), "plot-script" (the plotting scripts have run),
// "first-plot", "view-plots" (the interactive figures in view drawn), "all-plots".
(function(){
var COLORS=["#1f77b4","#ff7f0e","#2ca02c","#d62728","#9467bd","#8c564b","#e377c2",
            "#7f7f7f","#bcbd22","#17becf"];
var DASH={solid:"solid",dash:"dashed",dot:"dotted"};
var DASHES={solid:[],dash:[6],dot:[2,4]};  // the same on a canvas (BokehJS's patterns)
var specs=[],urgent=[],left=0,busy=false,all=false,state="idle",watch=null;
function mark(name){if(!performance.getEntriesByName(name).length){performance.mark(name);}}
function ready(){document.body.dataset.ready="1";}
function missing(){state="failed";document.getElementById("noscript").hidden=false;ready();}
function load(){
  if(state!=="idle"){if(state==="loaded"){pump();}return;}
  if(typeof Bokeh!=="undefined"&&Bokeh.Plotting){state="loaded";pump();return;}
  var hrefs=(document.body.dataset.plotScripts||"").split(" ").filter(Boolean);
  if(!hrefs.length){missing();return;}
  state="loading";mark("plot-script-requested");
  var waiting=hrefs.length;
  hrefs.forEach(function(href){
    var s=document.createElement("script");
    s.src=href;s.charset="utf-8";s.async=false;  // fetched together, run in order
    s.onload=function(){waiting-=1;
      if(!waiting&&state==="loading"){
        state="loaded";mark("plot-script");
        if(Bokeh.set_log_level){Bokeh.set_log_level("warn");}  // not a line per plot
        pump();}};
    s.onerror=missing;
    document.head.appendChild(s);
  });
}
function nums(a){
  var o=new Float64Array(a.length);
  for(var i=0;i<a.length;i++){o[i]=a[i]===null?NaN:a[i];}
  return o;
}
function range(ax,from0){
  if(ax.categories){
    var f=ax.categories.slice();if(ax.reversed){f.reverse();}
    return new Bokeh.FactorRange({factors:f});}
  var r={flipped:!!ax.reversed};if(from0){r.start=0;}
  return new Bokeh.DataRange1d(r);
}
function dark(c){  // a palette's colour (0xRRGGBBAA, or "#RRGGBB"): dark enough for white
  var v=typeof c==="number"?c>>>8:parseInt(String(c).slice(1,7),16);
  return 0.299*(v>>16&255)+0.587*(v>>8&255)+0.114*(v&255)<140;
}
function colors(series){  // each series' colour, the figure's and its preview's
  var k=0;
  return series.map(function(s){
    var c=s.color||COLORS[k%COLORS.length];if(s.kind!=="heatmap"){k+=1;}return c;});
}
function keys(spec){  // the legend's entries: each named line or markers series
  var cols=colors(spec.series),items=[];
  spec.series.forEach(function(s,i){
    if(s.name&&(s.kind==="line"||s.kind==="markers")){
      items.push({name:s.name,color:cols[i],dash:s.dash||"solid",width:s.width,index:i,
                  renderers:null,marker:s.kind==="markers"?(s.marker||"circle"):null});}});
  return items;
}
function shell(div,spec){  // title, the figure's box, legend: HTML, once for both drawings
  if(!div._fig){
    // far cheaper than BokehJS's title and legend (they cost each figure about a sixth
    // and a quarter of its drawing)
    if(spec.title){var head=document.createElement("div");head.className="title";
                   head.textContent=spec.title;div.appendChild(head);}
    var fig=document.createElement("div");fig.className="fig";div.appendChild(fig);
    var items=keys(spec),hist=spec.series.some(function(s){return s.kind==="histogram";});
    if(items.length>1||(items.length===1&&!hist)){legend(div,items);}
    div._fig=fig;div._keys=items;
  }
  return div._fig;
}
function legend(div,items){  // HTML, below the figure: a click hides or shows a series
  var box=document.createElement("div");box.className="legend";
  items.forEach(function(it){
    var e=document.createElement("span"),key=document.createElement("i");
    if(it.marker){key.className="mark";key.textContent=it.marker==="x"?"\u00d7":"\u25cf";
                  key.style.color=it.color;}
    else{key.style.borderTop=(it.width||2)+"px "+(it.dash==="solid"?"solid":it.dash==="dash"?
                                                  "dashed":"dotted")+" "+it.color;}
    e.appendChild(key);e.appendChild(document.createTextNode(it.name));e.title="hide / show";
    e.addEventListener("click",function(){
      if(!it.renderers){return;}  // a preview: nothing to hide yet
      var on=!it.renderers[0].visible;
      it.renderers.forEach(function(r){r.visible=on;});e.classList.toggle("off",!on);});
    box.appendChild(e);
  });
  div.appendChild(box);
}
function draw(div,spec){
  var series=spec.series,x=spec.x||{},y=spec.y||{},cols=colors(series),rend=[];
  var points=[],bars=[],cells=[];  // the renderers that show values on hover
  var hist=series.some(function(s){return s.kind==="histogram";});
  var cats=!!(x.categories||y.categories);
  var f=Bokeh.Plotting.figure({x_axis_label:x.title||null,
    y_axis_label:y.title||null,x_range:range(x,false),y_range:range(y,hist&&!y.reversed),
    sizing_mode:"stretch_both",match_aspect:!!spec.equal,
    tools:"pan,box_zoom,wheel_zoom,reset",active_scroll:null,toolbar_location:null,
    toolbar_inner:true});
  f.toolbar.logo=null;
  if(cats){f.xgrid.grid_line_color=null;f.ygrid.grid_line_color=null;}
  var fx=(x.title||"x"),fy=(y.title||"y");
  series.forEach(function(s,i){
    var color=cols[i],r=null,src,shown=[];
    if(s.kind==="line"||s.kind==="markers"){
      src=new Bokeh.ColumnDataSource({data:{x:nums(s.x),y:nums(s.y)}});
      if(s.kind==="line"){
        r=f.line({field:"x"},{field:"y"},{source:src,name:s.name||"",line_color:color,
          line_width:s.width||1.5,line_dash:DASH[s.dash||"solid"]});
        shown.push(r);
        if(s.markers){shown.push(f.scatter({field:"x"},{field:"y"},{source:src,
          marker:"circle",size:6,color:color}));}
      }else{
        r=f.scatter({field:"x"},{field:"y"},{source:src,name:s.name||"",
          marker:s.marker||"circle",size:s.size||8,color:color,line_width:2});
        shown.push(r);
      }
      points.push(r);
    }else if(s.kind==="histogram"){
      var e=s.edges,c=s.counts;
      src=new Bokeh.ColumnDataSource({data:{left:nums(e.slice(0,-1)),right:nums(e.slice(1)),
        top:nums(c),bottom:new Float64Array(c.length)}});
      r=f.quad({field:"left"},{field:"right"},{field:"bottom"},{field:"top"},
        {source:src,name:s.name||"",fill_color:color,fill_alpha:0.75,line_color:"#fff"});
      bars.push(r);
    }else if(s.kind==="heatmap"){
      var pal=s.palette==="diverging"?Bokeh.Palettes.RdBu11
                                     :Bokeh.Palettes.Viridis256;
      var map=new Bokeh.LinearColorMapper({palette:pal,low:s.zmin,high:s.zmax,
                                           nan_color:"#e8e8e8"});
      var xs=[],ys=[],zs=[],text=[],ink=[];
      s.y.forEach(function(b,i){s.x.forEach(function(a,j){
        var z=s.z[i][j],t=z===null?NaN:(z-s.zmin)/(s.zmax-s.zmin);
        t=Math.min(Math.max(t,0),1);
        xs.push(a);ys.push(b);zs.push(z===null?NaN:z);
        text.push(z===null?"":z.toFixed(s.digits===undefined?2:s.digits));
        ink.push(z!==null&&dark(pal[Math.round(t*(pal.length-1))])?"#fff":"#000");});});
      src=new Bokeh.ColumnDataSource({data:{x:xs,y:ys,z:zs,text:text,ink:ink}});
      r=f.rect({field:"x"},{field:"y"},1,1,{source:src,name:s.name||"",
        fill_color:{field:"z",transform:map},line_color:"#fff"});
      f.text({field:"x"},{field:"y"},{field:"text"},{source:src,text_align:"center",
        text_baseline:"middle",text_color:{field:"ink"},text_font_size:"12px"});
      f.add_layout(new Bokeh.ColorBar({color_mapper:map,width:12}),"right");
      cells.push([r,s.value||"value"]);
    }
    rend[i]=shown;
  });
  (spec.vlines||[]).forEach(function(v){
    f.add_layout(new Bokeh.Span({location:v.x,dimension:"height",line_width:2,
      line_color:v.color||"#a01010",line_dash:DASH[v.dash||"dash"]}));
    // an invisible point at the line, so that the ranges (and reset) keep it in view
    f.scatter([v.x],[0],{size:0,alpha:0});
  });
  // one hover tool per kind of series (a tool per series would cost each plot its views)
  if(points.length){f.add_tools(new Bokeh.HoverTool({renderers:points,
    tooltips:[["","$name"],[fx,"@x{%.5g}"],[fy,"@y{%.5g}"]],
    formatters:{"@x":"printf","@y":"printf"},mode:spec.hover==="x"?"vline":"mouse"}));}
  if(bars.length){f.add_tools(new Bokeh.HoverTool({renderers:bars,
    tooltips:[[fx,"@left{%.5g} to @right{%.5g}"],[fy,"@top"]],
    formatters:{"@left":"printf","@right":"printf"}}));}
  cells.forEach(function(c){f.add_tools(new Bokeh.HoverTool({renderers:[c[0]],
    tooltips:[[fx,"@x"],[fy,"@y"],[c[1],"@z{%.5g}"]],formatters:{"@z":"printf"}}));});
  // the figure fills the plot's box between its title and its legend, both HTML
  var fig=shell(div,spec);
  div._keys.forEach(function(it){it.renderers=rend[it.index];});
  // the toolbar (its buttons cost each plot a tenth of its drawing) once the pointer comes
  // over the plot, inside the frame (nothing moves); pan and hover work from the start
  fig.addEventListener("pointerenter",function(){
    if(!f.toolbar_location){f.toolbar_location="right";}});
  return Bokeh.Plotting.show(f,fig).then(function(view){
    // painted: the preview (above it until now) goes, in the same task (no blank frame)
    var p=fig.querySelector("canvas.preview");if(p){fig.removeChild(p);}
    return view;});
}
var PAD=0.05;  // a range's margin each side: DataRange1d's range_padding (0.1 of the span)
function extent(spec,from0){  // [[x0, x1], [y0, y1]], padded as the figure's ranges
  var b=[[Infinity,-Infinity],[Infinity,-Infinity]];
  function add(ax,v){  // (a spec's numbers are finite or null: JSON holds nothing else)
    var lo=b[ax][0],hi=b[ax][1];
    for(var i=0;i<v.length;i++){var a=v[i];if(a!==null){if(a<lo){lo=a;}if(a>hi){hi=a;}}}
    b[ax][0]=lo;b[ax][1]=hi;}
  spec.series.forEach(function(s){
    if(s.kind==="histogram"){add(0,s.edges);add(1,s.counts);add(1,[0]);}
    else{add(0,s.x);add(1,s.y);}});
  (spec.vlines||[]).forEach(function(v){add(0,[v.x]);add(1,[0]);});
  return b.map(function(r,ax){
    var lo=r[0],hi=r[1];
    if(!(hi>=lo)){lo=0;hi=1;}else if(hi===lo){lo-=1;hi+=1;}  // BokehJS's default span: 2
    else{var p=(hi-lo)*PAD;lo-=p;hi+=p;}
    return [ax&&from0?0:lo,hi];});
}
function ticks(r){  // about 6 round ticks (1, 2 or 5 times a power of ten), as BokehJS's
  var n=r[1]-r[0],m=Math.pow(10,Math.floor(Math.log10(n/6))),step=m;
  [2,5,10].forEach(function(f){if(Math.abs(6-n/(f*m))<Math.abs(6-n/step)){step=f*m;}});
  var at=[];
  // (at most 20: far from zero, a span below a double's resolution would stall i)
  for(var i=Math.ceil(r[0]/step);i*step<=r[1]+step*1e-9&&at.length<20;i++){at.push(i*step);}
  var big=Math.max(Math.abs(r[0]),Math.abs(r[1])),sci=big>=1e5||big<1e-3;
  var d=Math.max(0,-Math.floor(Math.log10(step)+1e-9));
  return {step:step,at:at,text:at.map(function(v){  // BokehJS's look: a true minus
    var t=Math.abs(v)<step*1e-6?(sci?"0.000e+0":"0"):
          sci?v.toExponential(3):String(parseFloat(v.toFixed(d)));  // 0.1, not 0.10
    return t.replace(/-/g,"\u2212");})};
}
function preview(fig,spec,w,h){  // a canvas of the figure's size: see the comment above
  var x=spec.x||{},y=spec.y||{},cols=colors(spec.series),r=window.devicePixelRatio||1;
  var hist=spec.series.some(function(s){return s.kind==="histogram";});
  var c=document.createElement("canvas");c.className="preview";
  c.width=Math.round(w*r);c.height=Math.round(h*r);  // (shown at the box's size, CSS)
  var g=c.getContext("2d");g.scale(r,r);g.fillStyle="#fff";g.fillRect(0,0,w,h);
  var e=extent(spec,hist&&!y.reversed),tx=ticks(e[0]),ty=ticks(e[1]);
  g.font="11px helvetica";
  var lw=Math.max.apply(null,ty.text.map(function(t){return g.measureText(t).width;}));
  // the frame where BokehJS puts it: 5 px borders, then ticks, labels and axis titles
  var L=5+(y.title?18:0)+lw+16,T=5,R=w-5,B=h-(x.title?45:25);
  if(spec.equal){  // one unit as long on both axes: the shorter range widened, centred
    var u=Math.max((e[0][1]-e[0][0])/(R-L),(e[1][1]-e[1][0])/(B-T));
    [[0,R-L],[1,B-T]].forEach(function(a){var m=(e[a[0]][0]+e[a[0]][1])/2;
      e[a[0]]=[m-u*a[1]/2,m+u*a[1]/2];});
    tx=ticks(e[0]);ty=ticks(e[1]);
  }
  // pixel = o + k * value (the hot loops below inline it)
  var kx=(R-L)/(e[0][1]-e[0][0])*(x.reversed?-1:1),ox=(x.reversed?R:L)-kx*e[0][0];
  var ky=(T-B)/(e[1][1]-e[1][0])*(y.reversed?-1:1),oy=(y.reversed?T:B)-ky*e[1][0];
  function X(v){return ox+kx*v;}
  function Y(v){return oy+ky*v;}
  g.lineWidth=1;g.strokeStyle="#e5e5e5";g.beginPath();
  tx.at.forEach(function(v){g.moveTo(Math.round(X(v))+0.5,T);g.lineTo(Math.round(X(v))+0.5,B);});
  ty.at.forEach(function(v){g.moveTo(L,Math.round(Y(v))+0.5);g.lineTo(R,Math.round(Y(v))+0.5);});
  g.rect(L+0.5,T+0.5,R-L-1,B-T-1);g.stroke();
  g.save();g.beginPath();g.rect(L,T,R-L,B-T);g.clip();
  spec.series.forEach(function(s,k){
    var col=cols[k];g.strokeStyle=col;g.fillStyle=col;g.setLineDash([]);
    if(s.kind==="histogram"){
      g.globalAlpha=0.75;g.strokeStyle="#fff";
      for(var i=0;i<s.counts.length;i++){
        var x0=X(s.edges[i]),x1=X(s.edges[i+1]),y1=Y(s.counts[i]||0),y0=Y(0);
        g.globalAlpha=0.75;g.fillRect(x0,y1,x1-x0,y0-y1);
        g.globalAlpha=1;g.strokeRect(x0,y1,x1-x0,y0-y1);}
    }else if(s.kind==="line"){
      g.lineWidth=s.width||1.5;g.setLineDash(DASHES[s.dash]||[]);
      g.beginPath();var on=false,xs=s.x,ys=s.y;
      for(var j=0;j<xs.length;j++){
        var xv=xs[j],yv=ys[j];
        if(xv===null||yv===null){on=false;}
        else if(on){g.lineTo(ox+kx*xv,oy+ky*yv);}else{g.moveTo(ox+kx*xv,oy+ky*yv);on=true;}}
      g.stroke();
    }
    if(s.kind==="markers"||(s.kind==="line"&&s.markers)){
      var d=s.kind==="line"?6:(s.size||8),cross=s.kind==="markers"&&s.marker==="x";
      g.setLineDash([]);g.lineWidth=s.kind==="line"?1:2;
      for(var q=0;q<s.x.length;q++){
        if(s.x[q]===null||s.y[q]===null){continue;}
        var px=X(s.x[q]),py=Y(s.y[q]);g.beginPath();
        if(cross){var a=0.35*d;  // as wide as BokehJS's cross of that size
                  g.moveTo(px-a,py-a);g.lineTo(px+a,py+a);
                  g.moveTo(px-a,py+a);g.lineTo(px+a,py-a);g.stroke();}
        else{g.arc(px,py,d/2,0,2*Math.PI);g.fill();}}
    }
    g.globalAlpha=1;
  });
  (spec.vlines||[]).forEach(function(v){
    g.strokeStyle=v.color||"#a01010";g.lineWidth=2;
    g.setLineDash(DASHES[v.dash||"dash"]||[]);
    g.beginPath();g.moveTo(X(v.x),T);g.lineTo(X(v.x),B);g.stroke();});
  g.restore();
  g.strokeStyle="#000";g.fillStyle="#444";g.lineWidth=1;g.beginPath();  // axes and ticks
  g.moveTo(L,B+0.5);g.lineTo(R,B+0.5);g.moveTo(L-0.5,T);g.lineTo(L-0.5,B);
  tx.at.forEach(function(v){var p=Math.round(X(v))+0.5;g.moveTo(p,B-2);g.lineTo(p,B+6);});
  ty.at.forEach(function(v){var p=Math.round(Y(v))+0.5;g.moveTo(L+2,p);g.lineTo(L-6,p);});
  g.stroke();
  g.textAlign="center";g.textBaseline="top";
  tx.at.forEach(function(v,i){if(X(v)>=L-1&&X(v)<=R+1){g.fillText(tx.text[i],X(v),B+9);}});
  g.textAlign="right";g.textBaseline="middle";
  ty.at.forEach(function(v,i){if(Y(v)>=T-1&&Y(v)<=B+1){g.fillText(ty.text[i],L-9,Y(v));}});
  g.font="italic 13px helvetica";g.textAlign="center";g.textBaseline="bottom";
  if(x.title){g.fillText(x.title,(L+R)/2,h-5);}
  if(y.title){g.save();g.translate(5,(T+B)/2);g.rotate(-Math.PI/2);g.textBaseline="top";
              g.fillText(y.title,0,0);g.restore();}
  fig.appendChild(c);
}
function previews(list){  // the previews of these plots (their spec elements) not drawn yet
  var todo=[],n=0;
  function failed(s,e){console.error("plot "+s.dataset.target+" not previewed: "+e);}
  list.forEach(function(s){
    try{
      var div=document.getElementById(s.dataset.target),spec=parsed(s);
      if(!div||div._fig||spec.series.some(function(t){return t.kind==="heatmap";})||
         (spec.x||{}).categories||(spec.y||{}).categories){return;}
      todo.push([shell(div,spec),spec,s]);
    }catch(e){failed(s,e);}});  // its figure is still drawn: a preview is only a head start
  // every box first, then their sizes (one layout for all), then the canvases
  todo.forEach(function(t){t.push(t[0].clientWidth,t[0].clientHeight);});
  todo.forEach(function(t){
    try{preview(t[0],t[1],t[3],t[4]);n+=1;}catch(e){failed(t[2],e);}});
  return n;
}
function parsed(s){return s._spec||(s._spec=JSON.parse(s.textContent));}
function onScreen(name){  // a mark in the task after the next frame (what was drawn is shown)
  requestAnimationFrame(function(){
    var ch=new MessageChannel();ch.port1.onmessage=function(){mark(name);};
    ch.port2.postMessage(0);});
}
function pump(){
  if(busy||state!=="loaded"){return;}
  var s=null;
  while(urgent.length&&!s){s=urgent.shift();if(s.dataset.drawn){s=null;}}
  if(!s&&!all){return;}
  while(!s&&specs.length){s=specs.shift();if(s.dataset.drawn){s=null;}}
  if(!s){return;}
  busy=true;s.dataset.drawn="1";
  var div=document.getElementById(s.dataset.target);
  function done(){
    busy=false;left-=1;s._spec=null;  // drawn: its parsed copy is not needed again
    if(!urgent.length){mark("view-plots");}
    if(!left){mark("all-plots");if(watch){watch.disconnect();}ready();return;}
    setTimeout(pump,0);
  }
  function failed(e){console.error("plot "+s.dataset.target+" not drawn: "+e);done();}
  var shown;
  try{shown=draw(div,parsed(s));}catch(e){failed(e);return;}
  shown.then(function(){div.dataset.drawn="1";mark("first-plot");done();},failed);
}
function drawAll(){all=true;if(left){load();}}
function start(){
  sortable();
  specs=Array.prototype.slice.call(
    document.querySelectorAll('script[type="application/json"].plot-spec'));
  left=specs.length;
  if(!left){ready();return;}
  if(!("IntersectionObserver" in window)){drawAll();return;}
  var byTarget={};
  specs.forEach(function(s){byTarget[s.dataset.target]=s;});
  watch=new IntersectionObserver(function(entries){
    var near=[];
    entries.forEach(function(e){
      if(e.isIntersecting){near.push(byTarget[e.target.id]);watch.unobserve(e.target);}});
    if(near.length){previews(near);urgent=urgent.concat(near);load();}
  },{rootMargin:"0px"});
  specs.forEach(function(s){
    var d=document.getElementById(s.dataset.target);if(d){watch.observe(d);}});
  // the plots in the window the page opens at: asked for now, not a frame later when the
  // observer first reports; their previews painted at once
  var first=inWindow();
  if(first.length){load();if(previews(first)){onScreen("view-previews");}}
}
function inWindow(){  // the plots in the window the page opens at: its top, or its #target's
  var id=location.hash.slice(1),t=id&&document.getElementById(decodeURIComponent(id));
  var top=t?t.getBoundingClientRect().top+scrollY:scrollY,h=innerHeight;
  return specs.filter(function(s){
    var d=document.getElementById(s.dataset.target);if(!d){return false;}
    var r=d.getBoundingClientRect(),y=r.top+scrollY;return y<top+h&&y+r.height>top;});
}
function sortable(){
  document.querySelectorAll('table.sortable').forEach(function(tab){
    tab.querySelectorAll('th').forEach(function(th,col){
      th.classList.add('sort');
      th.addEventListener('click',function(){
        var body=tab.tBodies[0],rows=Array.prototype.slice.call(body.rows);
        var up=th.dataset.dir!=="up";th.dataset.dir=up?"up":"down";
        rows.sort(function(a,b){
          var x=a.cells[col],y=b.cells[col];
          var u=parseFloat(x.dataset.value),v=parseFloat(y.dataset.value);
          var r=(isNaN(u)||isNaN(v))?x.textContent.localeCompare(y.textContent):u-v;
          return up?r:-r;});
        var frag=document.createDocumentFragment();
        rows.forEach(function(r){frag.appendChild(r);});
        body.appendChild(frag);
      });
    });
  });
}
window.finrocketPage={start:start,drawAll:drawAll};
})();
