"""The browser pages: the layout the scenario apps share (:mod:`abm.pages.page`), the generic
page of any model (:mod:`abm.pages.viz_page`, its sidebar read from the model in
:mod:`abm.pages.viz_inputs`), the app ``abm viz`` serves for a model without its own
(:mod:`abm.pages.viz_app`), and the server's settings (:mod:`abm.pages.viz`).

Pages sit on the core (:mod:`abm.core`) and never import the command line; importing this
package imports no browser library (docs/layers.md).
"""
